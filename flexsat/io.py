"""Results, stability maps, linear models and JSON documents as files (public).

The implementation is ``flexsat._interface._io``; importing it registers the results layout of
``Trajectory.to_xarray`` and the linear-model writer of ``LinearModel.save``."""

from __future__ import annotations

from ._interface._io import ENGINE as ENGINE
from ._interface._io import stability_map_to_dataset as stability_map_to_dataset
from ._interface._io import JSON_SCHEMAS as JSON_SCHEMAS
from ._interface._io import dumps_json as dumps_json
from ._interface._io import json_document as json_document
from ._interface._io import load_linear_model as load_linear_model
from ._interface._io import linear_model_format as linear_model_format
from ._interface._io import linear_model_dict as linear_model_dict
from ._interface._io import save_linear_model as save_linear_model
from ._interface._io import load_results as load_results
from ._interface._io import run_labels as run_labels
from ._interface._io import save_results as save_results
from ._interface._io import save_stability_map as save_stability_map
from ._interface._io import trajectory_to_dataset as trajectory_to_dataset
from ._interface._io import write_json as write_json
from ._interface._io import __all__ as __all__
