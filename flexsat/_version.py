"""The installed package's version (from its metadata; the one source of ``__version__``)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("flexsat")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
