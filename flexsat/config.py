"""TOML configuration (public): ``load_config``, ``parse_config``, ``Config``, the default text.

The implementation is ``flexsat._interface._config``."""

from __future__ import annotations

from ._interface._config import DEFAULT_TOML as DEFAULT_TOML
from ._interface._config import DESIGN_TOML_EXAMPLE as DESIGN_TOML_EXAMPLE
from ._interface._config import parse_epoch as parse_epoch
from ._interface._config import Config as Config
from ._interface._config import config_from_models as config_from_models
from ._interface._config import load_config as load_config
from ._interface._config import parse_config as parse_config
from ._interface._config import __all__ as __all__
