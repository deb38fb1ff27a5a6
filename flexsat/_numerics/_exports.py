"""Where the result types find their file and xarray layouts, which belong to the interface.

Every result type's conversion to an ``xarray.Dataset`` and every writer of a result file lives in
``flexsat._interface._io`` (one home for file formats). The result types sit in lower layers
(``Trajectory`` and ``LinearModel`` in numerics, ``StabilityMap`` in studies), which never
import the interface; so ``flexsat._interface._io`` registers its functions here when it is
imported, and the methods (``Trajectory.to_xarray``, ``StabilityMap.to_xarray``,
``LinearModel.save``) look them up. ``import flexsat`` imports it with the first public name
used, so through the public API they are always there.
"""

from __future__ import annotations

from collections.abc import Callable

# what -> the registered function: "trajectory.to_xarray", "stability_map.to_xarray",
# "linear_model.save"
_REGISTERED: dict[str, Callable] = {}


def register(what: str, function: Callable) -> None:
    """Register the interface's function for `what` (``flexsat._interface._io`` does)."""
    _REGISTERED[what] = function


def exported(what: str) -> Callable:
    """The registered function for `what`.

    **Raises:** ``RuntimeError`` in one line when nothing registered it (a lower module used
    without ``flexsat``'s public API)."""
    try:
        return _REGISTERED[what]
    except KeyError:
        raise RuntimeError(
            f"{what} needs flexsat's file layouts: import flexsat.io (or use flexsat's public "
            "names, which import it)"
        ) from None


__all__ = ["exported", "register"]
