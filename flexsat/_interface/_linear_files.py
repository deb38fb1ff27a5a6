"""The linear model's files (``flexsat.linear_model``, ``flexsat linearize``; docs/linearize.md):
``save_linear_model`` writes ``.npz``, ``.mat`` (scipy) or ``.json`` by suffix, atomically;
``load_linear_model`` reads them back (files of the previous layout too). Public through
``flexsat.io``.
"""

from __future__ import annotations

import io as io_module
import json
from pathlib import Path

import numpy as np

from .._numerics._exports import register
from .._numerics._linear_model import (
    ARRAYS,
    NAMES,
    SCHEMA,
    UNITS,
    LinearModel,
    deprecated_names,
)
from ._files import write_bytes, write_text


LINEAR_MODEL_SUFFIXES = (".npz", ".mat", ".json")
_TEXT_FIELDS = ("schema", "flexsat_version", "orientation", "config_toml")


def linear_model_format(path: str | Path) -> str:
    """The format of a linear-model file from its suffix: ``.npz``, ``.mat`` or ``.json``.

    **Raises:** ``ValueError`` for another suffix; ``ImportError`` for ``.mat`` without scipy.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in LINEAR_MODEL_SUFFIXES:
        raise ValueError(
            f"{path}: unknown linear-model format {suffix or '(no suffix)'!r}: "
            "the file name must end in .npz, .mat or .json"
        )
    if suffix == ".mat":
        try:
            import scipy.io  # noqa: F401
        except ImportError:
            raise ImportError(
                f"{path}: writing MATLAB .mat files needs scipy: pip install scipy "
                "(or write .npz or .json)"
            ) from None
    return suffix


def _complex_json(a: np.ndarray):
    if np.iscomplexobj(a):
        return {"real": a.real.tolist(), "imag": a.imag.tolist()}
    return a.tolist()


def linear_model_dict(model: LinearModel) -> dict:
    """The JSON document of a linear model: every array as nested lists (complex arrays as
    ``{"real": ..., "imag": ...}``), `units` a dict of array name to unit, the names as lists."""
    doc = {name: getattr(model, name) for name in _TEXT_FIELDS}
    doc["stable"] = bool(model.stable)
    doc.update({name: list(getattr(model, name)) for name in NAMES})
    doc.update({name: list(v) for name, v in deprecated_names(model).items()})
    doc["units"] = dict(UNITS)
    doc.update({name: _complex_json(a) for name, a in model.arrays().items()})
    return doc


def save_linear_model(model: LinearModel, path: str | Path) -> Path:
    """Write a ``LinearModel`` atomically, in the format of `path`'s suffix.

    The arrays are ``LinearModel.arrays()``: the state-space quadruple `A`, `B`, `C`, `D` (`D` the
    zero feedthrough, (outputs, inputs)) beside the second-order `M`, `D_damping`, `K` and the
    rest. ``.npz``: one array per field, the names as string arrays (and, for one release,
    `q_names_deprecated` and `x_names_deprecated`: the older spelling of the coordinate names),
    `units` a (k, 2) string array of (array name, unit), the text fields as 0-d strings.
    ``.mat``: the same variables, names as cell arrays, `units` a struct (field = array name).
    ``.json``: ``linear_model_dict``.

    **Raises:** as ``linear_model_format``.
    """
    path = Path(path)
    suffix = linear_model_format(path)
    if suffix == ".json":
        return write_text(path, json.dumps(linear_model_dict(model)) + "\n")
    data: dict = dict(model.arrays())
    data.update({name: np.asarray(getattr(model, name)) for name in _TEXT_FIELDS})
    data["stable"] = np.asarray(bool(model.stable))
    buf = io_module.BytesIO()
    if suffix == ".npz":
        data.update({name: np.asarray(getattr(model, name), dtype=str) for name in NAMES})
        data.update({k: np.asarray(v, dtype=str) for k, v in deprecated_names(model).items()})
        data["units"] = np.array(list(UNITS.items()), dtype=str)
        np.savez(buf, **data)
    else:
        import scipy.io

        data.update({name: np.asarray(getattr(model, name), dtype=object) for name in NAMES})
        data.update({k: np.asarray(v, dtype=object) for k, v in deprecated_names(model).items()})
        data["units"] = dict(UNITS)
        data["stable"] = np.asarray(int(model.stable))
        scipy.io.savemat(buf, data, do_compression=True, oned_as="column")
    return write_bytes(path, buf.getvalue())


def _from_json_array(v):
    if isinstance(v, dict):
        return np.asarray(v["real"]) + 1j * np.asarray(v["imag"])
    return np.asarray(v, dtype=float)


# Absent from the files of the previous layout, where `D` was the damping matrix.
_ADDED = ("D_damping",)


def _second_order_and_feedthrough(arrays: dict, n_y: int, n_u: int, path) -> dict:
    """`arrays` with `D_damping` and without the files' `D` (the model derives its feedthrough).

    A file without `D_damping` is of the previous layout: its `D`, square (3+N, 3+N), is the
    damping matrix. Otherwise `D` is the state-space feedthrough, zero (outputs, inputs).
    """
    arrays = dict(arrays)
    n_p = np.shape(arrays["M"])[0]
    d = np.asarray(arrays.pop("D"), float)
    if "D_damping" not in arrays:
        if d.shape != (n_p, n_p):
            raise ValueError(
                f"{path}: no D_damping, and D {d.shape} is not the ({n_p}, {n_p}) damping "
                "matrix of the previous layout"
            )
        arrays["D_damping"] = d
    elif d.shape != (n_y, n_u) or np.any(d != 0):
        raise ValueError(
            f"{path}: D must be the zero feedthrough ({n_y}, {n_u}) of a flexsat linear model"
        )
    return arrays


def load_linear_model(path: str | Path) -> LinearModel:
    """Read a linear model written by ``save_linear_model`` (any of the three formats).

    Files of the previous layout (before `D` was the state-space feedthrough: no `D_damping`,
    and `D` the (3+N, 3+N) damping matrix) are read too: their `D` becomes `D_damping`, and the
    feedthrough is the zero one, as in every flexsat model.

    **Raises:** ``ValueError`` for an unknown suffix, a file of another schema, or a `D` that is
    neither the zero feedthrough nor (without `D_damping`) the previous layout's damping matrix.
    """
    path = Path(path)
    suffix = linear_model_format(path)
    if suffix == ".json":
        doc = json.loads(path.read_text(encoding="utf-8"))
        arrays = {
            name: _from_json_array(doc[name])
            for name in ARRAYS
            if name in doc or name not in _ADDED
        }
        text = {name: doc[name] for name in _TEXT_FIELDS}
        names = {name: tuple(doc[name]) for name in NAMES}
        stable = bool(doc["stable"])
    elif suffix == ".npz":
        with np.load(path, allow_pickle=False) as f:
            arrays = {name: f[name] for name in ARRAYS if name in f or name not in _ADDED}
            text = {name: str(f[name]) for name in _TEXT_FIELDS}
            names = {name: tuple(str(x) for x in f[name]) for name in NAMES}
            stable = bool(f["stable"])
    else:
        import scipy.io

        f = scipy.io.loadmat(path, simplify_cells=True)
        arrays = {
            name: np.asarray(f[name]) for name in ARRAYS if name in f or name not in _ADDED
        }
        # MATLAB has no 1-d arrays: the vectors come back as they were saved, columns flattened
        arrays = {
            name: a.reshape(-1) if a.ndim == 2 and 1 in a.shape and name not in _MATRICES else a
            for name, a in arrays.items()
        }
        text = {name: str(f[name]) if np.size(f[name]) else "" for name in _TEXT_FIELDS}
        names = {name: tuple(str(x) for x in np.atleast_1d(f[name])) for name in NAMES}
        stable = bool(f["stable"])
    if text["schema"] != SCHEMA:
        raise ValueError(f"{path}: schema {text['schema']!r} is not {SCHEMA!r}")
    # an empty B_control (no [control] commands) loses its shape in some formats
    n_x, n_c = arrays["A"].shape[0], len(names["u_names"]) - 3
    arrays = _second_order_and_feedthrough(arrays, len(names["y_names"]), 3 + n_c, path)
    arrays["B_control"] = np.asarray(arrays["B_control"], float).reshape(n_x, n_c)
    arrays["orbital_rate_rad_s"] = float(arrays["orbital_rate_rad_s"])
    arrays["max_real_part_rad_s"] = float(arrays["max_real_part_rad_s"])
    return LinearModel(**arrays, **names, **text, stable=stable)


# The two-dimensional arrays (kept as they are when a .mat file is read back).
_MATRICES = (
    "M D_damping D_structural G D_control K K_control A A_open B B_torque B_control F_control C D "
    "eigenvectors"
).split()

register("linear_model.save", save_linear_model)


__all__ = [
    "LINEAR_MODEL_SUFFIXES",
    "linear_model_dict",
    "linear_model_format",
    "load_linear_model",
    "save_linear_model",
]
