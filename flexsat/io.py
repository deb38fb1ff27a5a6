"""Results as ``xarray.Dataset`` and their netCDF files (h5netcdf engine).

Layout of a results dataset (dimension ``time``; SI units, radians):

- `time` (s); `quaternion` (time, quaternion_component) scalar-first, orbital frame -> body;
  `dcm` (time, body_axis, orbital_axis) with C[i, j] = x_i . z_j;
- `pitch`, `yaw`, `roll` (rad), offsets from the nominal orientation (2-3-1 sequence);
- `omega` (time, body_axis): the body's inertial angular velocity in body axes (rad/s);
- `modal_q`, `modal_qdot` (time, modal): the 4n modal coordinates (m, m/s), ordered boom 1
  in-plane, boom 1 out-of-plane, boom 2 in-plane, boom 2 out-of-plane (coordinates
  `modal_boom`, `modal_plane`, `modal_index` label them);
- `tip_position` (time, boom, body_axis): tips in body axes relative to the hub's centre of mass
  (m); `tip_deflection`: the same minus the undeformed tips;
- `jacobi` (time): the energy in the orbiting frame (J), NaN on elliptic orbits where it is not
  an integral; `true_anomaly` (time) (rad);
- `boom_root`, `boom_axis`, `boom_inplane` (boom, body_axis): the undeformed boom geometry;
- `thermal_curvature` (time, boom, bending_plane) (1/m), only with a ``[thermal]`` table: the
  booms' thermal curvatures (``flexsat._thermal``).

Dataset attributes: `config_toml` (the full configuration, see ``flexsat.config``),
`flexsat_version`, `orientation`, `created` (UTC, ISO 8601), `num_steps`, `orbital_period_s`,
`n_modes`.

Linear models (``flexsat.linear_model``, ``flexsat linearize``; docs/linearize.md):
``save_linear_model`` writes ``.npz``, ``.mat`` (scipy) or ``.json`` by suffix,
``load_linear_model`` reads them back.
"""

from __future__ import annotations

import datetime
import io as io_module
import json
from pathlib import Path

import numpy as np
import xarray as xr

from ._files import atomic_output, write_bytes, write_text
from ._numerics._linear_model import (
    ARRAYS,
    NAMES,
    SCHEMA,
    UNITS,
    LinearModel,
    register_linear_model_writer,
)
from ._numerics._simulate import register_dataset_converter
from ._physics._satellite import boom_geometry

ENGINE = "h5netcdf"

# name: (dims after time, units, long_name)
_VARIABLES = {
    "quaternion": (
        ("quaternion_component",),
        "1",
        "attitude quaternion (scalar first), orbital frame to body frame",
    ),
    "dcm": (
        ("body_axis", "orbital_axis"),
        "1",
        "direction-cosine matrix C[i, j] = x_i . z_j (body axis i, orbital axis j)",
    ),
    "pitch": ((), "rad", "pitch angle from the nominal orientation (about the orbit normal)"),
    "yaw": ((), "rad", "yaw angle from the nominal orientation"),
    "roll": ((), "rad", "roll angle from the nominal orientation"),
    "omega": (("body_axis",), "rad/s", "inertial angular velocity of the hub, body axes"),
    "modal_q": (("modal",), "m", "modal coordinates of boom bending"),
    "modal_qdot": (("modal",), "m/s", "modal velocities of boom bending"),
    "tip_position": (
        ("boom", "body_axis"),
        "m",
        "boom tip position, body axes, relative to the hub's centre of mass",
    ),
    "tip_deflection": (
        ("boom", "body_axis"),
        "m",
        "boom tip displacement from the undeformed tip, body axes",
    ),
    "jacobi": ((), "J", "Jacobi integral (energy in the orbiting frame); NaN if not defined"),
    "true_anomaly": ((), "rad", "true anomaly of the orbit"),
}


def _version() -> str:
    from ._version import __version__

    return __version__


def trajectory_to_dataset(traj) -> xr.Dataset:
    """A ``Trajectory`` as an ``xarray.Dataset`` (layout in the module docstring).

    **Arguments:**

    - `traj`: a ``flexsat.Trajectory``. If it carries no configuration text (``simulate`` called
      without ``config_toml``), one is rebuilt from its models, with the run's duration and
      number of saves.

    **Returns:** the dataset, every variable with `units` and `long_name` attributes.
    """
    n = int(traj.satellite.n_modes)
    time = np.asarray(traj.time, dtype=float)
    data_vars = {}
    for name, (dims, units, long_name) in _VARIABLES.items():
        data_vars[name] = (
            ("time", *dims),
            np.asarray(getattr(traj, name), dtype=float),
            {"units": units, "long_name": long_name},
        )
    roots, axes, inplane = (np.asarray(a, dtype=float) for a in boom_geometry(traj.satellite.booms))
    for name, value, units, long_name in (
        ("boom_root", roots, "m", "boom root, body axes, relative to the hub's centre of mass"),
        ("boom_axis", axes, "1", "unit vector along the undeformed boom, body axes"),
        ("boom_inplane", inplane, "1", "unit in-plane bending direction of the boom, body axes"),
    ):
        data_vars[name] = (("boom", "body_axis"), value, {"units": units, "long_name": long_name})
    coords = {
        "time": ("time", time, {"units": "s", "long_name": "time since the start of the run"}),
        "quaternion_component": ("quaternion_component", ["q0", "q1", "q2", "q3"]),
        "body_axis": ("body_axis", ["x1", "x2", "x3"]),
        "orbital_axis": ("orbital_axis", ["z1", "z2", "z3"]),
        "boom": ("boom", np.array([1, 2])),
        "modal_boom": ("modal", np.repeat([1, 2], 2 * n)),
        "modal_plane": ("modal", np.tile(np.repeat(["in-plane", "out-of-plane"], n), 2)),
        "modal_index": ("modal", np.tile(np.arange(1, n + 1), 4)),
    }
    config_toml = traj.config_toml
    if not config_toml:
        from .config import config_from_models

        cfg = config_from_models(
            traj.satellite,
            traj.orbit,
            traj.initial,
            duration=float(time[-1]),
            saves=len(time),
            rtol=traj.rtol,
            atol=traj.atol,
            solver=traj.solver,
            max_steps=traj.max_steps,
        )
        config_toml = cfg.to_toml()
    data_vars.update(_aux_variables(traj, config_toml))
    if "thermal_curvature" in data_vars:
        coords["bending_plane"] = ("bending_plane", ["in-plane", "out-of-plane"])
    attrs = {
        "title": "flexsat simulation results",
        "config_toml": config_toml,
        "flexsat_version": _version(),
        "orientation": traj.initial.orientation,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "num_steps": int(traj.num_steps),
        "orbital_period_s": float(traj.orbit.period),
        "n_modes": n,
    }
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _aux_variables(traj, config_toml: str) -> dict:
    """Named variables for the loads' auxiliary states, when the configuration's model tables say
    which load owns which columns of ``traj.aux`` (only ``[thermal]`` has named states so far)."""
    aux = np.asarray(traj.aux, dtype=float)
    if aux.ndim != 2 or aux.shape[1] == 0 or "[thermal]" not in config_toml:
        return {}
    import tomllib

    from ._physics._thermal import ThermalBending
    from .config import parse_config

    try:
        loads = parse_config(tomllib.loads(config_toml)).loads
    except ValueError:
        return {}
    if sum(int(load.n_aux) for load in loads) != aux.shape[1]:
        return {}  # the run's loads are not those of its configuration
    out, start = {}, 0
    for load in loads:
        m = int(load.n_aux)
        if isinstance(load, ThermalBending):
            out["thermal_curvature"] = (
                ("time", "boom", "bending_plane"),
                aux[:, start : start + m].reshape(-1, 2, 2),
                {"units": "1/m", "long_name": "thermal curvature of the booms (solar heating)"},
            )
        start += m
    return out


def save_results(ds: xr.Dataset, path: str | Path) -> None:
    """Write a results dataset to a netCDF-4 file (h5netcdf engine), atomically: a kill at any
    instant leaves the old file or the complete new one (``flexsat._files.atomic_output``)."""
    with atomic_output(path) as tmp:
        ds.to_netcdf(tmp, engine=ENGINE)


def load_results(path: str | Path) -> xr.Dataset:
    """Read a results file written by ``save_results`` (fully loaded; the file is closed).

    **Raises:** ``FileNotFoundError`` if there is no such file; ``ValueError`` if it is not a
    flexsat results file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file not found: {path}")
    try:
        with xr.open_dataset(path, engine=ENGINE) as ds:
            ds = ds.load()
    except OSError as err:
        raise ValueError(f"{path}: not a readable netCDF-4 file ({err})") from None
    missing = [v for v in ("pitch", "yaw", "roll", "tip_deflection") if v not in ds]
    if missing:
        raise ValueError(f"{path}: not a flexsat results file (no {', '.join(missing)})")
    return ds


register_dataset_converter(trajectory_to_dataset)


def write_json(data: dict, path: str | Path, indent: int | None = 2) -> Path:
    """Write a JSON document (a result's ``as_dict()``) with a final newline, atomically."""
    return write_text(path, json.dumps(data, indent=indent) + "\n")


def save_stability_map(result, path: str | Path) -> Path:
    """Write a ``StabilityMap``: JSON for ``.json``, else NetCDF-4 (atomically, both)."""
    path = Path(path)
    if path.suffix == ".json":
        write_json(result.as_dict(), path, indent=None)
    else:
        with atomic_output(path) as tmp:
            result.to_xarray().to_netcdf(tmp, engine=ENGINE)
    return path


# --- linear models -----------------------------------------------------------------------------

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
    doc["units"] = dict(UNITS)
    doc.update({name: _complex_json(a) for name, a in model.arrays().items()})
    return doc


def save_linear_model(model: LinearModel, path: str | Path) -> Path:
    """Write a ``LinearModel`` atomically, in the format of `path`'s suffix.

    ``.npz``: one array per field, the names as string arrays, `units` a (k, 2) string array of
    (array name, unit), the text fields as 0-d strings. ``.mat``: the same variables, names as
    cell arrays, `units` a struct (field = array name). ``.json``: ``linear_model_dict``.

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
        data["units"] = np.array(list(UNITS.items()), dtype=str)
        np.savez(buf, **data)
    else:
        import scipy.io

        data.update({name: np.asarray(getattr(model, name), dtype=object) for name in NAMES})
        data["units"] = dict(UNITS)
        data["stable"] = np.asarray(int(model.stable))
        scipy.io.savemat(buf, data, do_compression=True, oned_as="column")
    return write_bytes(path, buf.getvalue())


def _from_json_array(v):
    if isinstance(v, dict):
        return np.asarray(v["real"]) + 1j * np.asarray(v["imag"])
    return np.asarray(v, dtype=float)


def load_linear_model(path: str | Path) -> LinearModel:
    """Read a linear model written by ``save_linear_model`` (any of the three formats).

    **Raises:** ``ValueError`` for an unknown suffix or a file of another schema.
    """
    path = Path(path)
    suffix = linear_model_format(path)
    if suffix == ".json":
        doc = json.loads(path.read_text(encoding="utf-8"))
        arrays = {name: _from_json_array(doc[name]) for name in ARRAYS}
        text = {name: doc[name] for name in _TEXT_FIELDS}
        names = {name: tuple(doc[name]) for name in NAMES}
        stable = bool(doc["stable"])
    elif suffix == ".npz":
        with np.load(path, allow_pickle=False) as f:
            arrays = {name: f[name] for name in ARRAYS}
            text = {name: str(f[name]) for name in _TEXT_FIELDS}
            names = {name: tuple(str(x) for x in f[name]) for name in NAMES}
            stable = bool(f["stable"])
    else:
        import scipy.io

        f = scipy.io.loadmat(path, simplify_cells=True)
        arrays = {name: np.asarray(f[name]) for name in ARRAYS}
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
    arrays["B_control"] = np.asarray(arrays["B_control"], float).reshape(n_x, n_c)
    arrays["orbital_rate_rad_s"] = float(arrays["orbital_rate_rad_s"])
    arrays["max_real_part_rad_s"] = float(arrays["max_real_part_rad_s"])
    return LinearModel(**arrays, **names, **text, stable=stable)


# The two-dimensional arrays (kept as they are when a .mat file is read back).
_MATRICES = (
    "M D D_structural G D_control K K_control A A_open B B_torque B_control F_control C "
    "eigenvectors"
).split()

register_linear_model_writer(save_linear_model)


__all__ = [
    "load_linear_model",
    "linear_model_format",
    "linear_model_dict",
    "save_linear_model",
    "load_results",
    "save_results",
    "save_stability_map",
    "trajectory_to_dataset",
    "write_json",
]
