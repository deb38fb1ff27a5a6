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
  booms' thermal curvatures (``flexsat._physics._thermal``);
- `position_eci`, `velocity_eci` (time, eci_axis): the centre of mass on its Keplerian orbit in
  the Earth-centred inertial frame of the orbit elements (m, m/s; attribute `inertial_frame`);
- `quaternion_eci` (time, quaternion_component): scalar first, ECI frame to body (the same
  convention as `quaternion`: ``dcm_from_quat(q)`` is C_eci, v_body = C_eci v_eci);
- `time_utc` (time), only with ``[orbit] epoch``: the UTC time, written as CF time (``seconds
  since EPOCH``), read back by xarray as ``datetime64``.

CF-1.10: every variable has `long_name`, every numeric one `units` (``"1"``: dimensionless);
`time_utc` has `standard_name` ``time``. `time` itself stays in seconds from the start (``s``).

Dataset attributes: `Conventions` (``CF-1.10``), `config_toml` (the full configuration, see
``flexsat.config``), `flexsat_version`, `orientation`, `created` (UTC, ISO 8601), `num_steps`,
`orbital_period_s`, `n_modes`, `inertial_frame`, `epoch` (only with ``[orbit] epoch``).

Linear models' files are ``_linear_files``'s (``save_linear_model``, ``load_linear_model``),
re-exported here: ``flexsat.io`` is the one public home of every file format.
"""

from __future__ import annotations

import datetime
import functools
import json
from pathlib import Path

import numpy as np
import xarray as xr

from .._numerics._exports import register
from .._physics._attitude import quat_from_dcm
from .._physics._satellite import boom_geometry
from .._studies._stability import STATUS_NAMES, parameter_units
from .._version import __version__
from ._files import write_bytes, write_text
from ._linear_files import linear_model_dict as linear_model_dict
from ._linear_files import linear_model_format as linear_model_format
from ._linear_files import load_linear_model as load_linear_model
from ._linear_files import save_linear_model as save_linear_model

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
        "time": (
            "time",
            time,
            {"units": "s", "long_name": "time since the start of the run", "axis": "T"},
        ),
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
        from ._config import config_from_models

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
    data_vars.update(_inertial_variables(traj))
    coords["eci_axis"] = ("eci_axis", ["X", "Y", "Z"])
    epoch = _epoch_of(config_toml)
    if epoch is not None:
        stamp = epoch.strftime("%Y-%m-%dT%H:%M:%SZ") if not epoch.microsecond else epoch.isoformat()
        base = np.datetime64(epoch.replace(tzinfo=None), "ns")
        coords["time_utc"] = (
            "time",
            base + np.round(time * 1e9).astype("timedelta64[ns]"),
            {"standard_name": "time", "long_name": f"UTC time (epoch {stamp} + time)"},
        )
    _label_coordinates(coords)
    attrs = {
        "Conventions": "CF-1.10",
        "title": "flexsat simulation results",
        "config_toml": config_toml,
        "flexsat_version": __version__,
        "orientation": traj.initial.orientation,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "num_steps": int(traj.num_steps),
        "orbital_period_s": float(traj.orbit.period),
        "n_modes": n,
        "inertial_frame": INERTIAL_FRAME,
    }
    if epoch is not None:
        attrs["epoch"] = stamp
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
    if epoch is not None:
        ds["time_utc"].encoding.update({"units": f"seconds since {stamp}", "dtype": "float64"})
    return ds


INERTIAL_FRAME = (
    "Earth-centred inertial (ECI) axes X, Y, Z of the orbit elements: the orbit's perifocal "
    "frame rotated by R3(-raan) R1(-inclination) R3(-arg_perigee) ([orbit] inclination, raan, "
    "arg_perigee); Z is the pole of the reference plane, X the direction the ascending node's "
    "longitude (raan) is measured from. With the default elements (all 0) it is the perifocal "
    "frame: X to perigee, Z along the orbit normal"
)


# Saves per block of the inertial variables (bounded temporaries; one compiled program for
# every long run, a power of two of at least 64 saves for shorter ones).
INERTIAL_BLOCK = 8192


@functools.cache
def _frames():
    """The compiled orbital frames `(r, v, z)` at an array of true anomalies (one program per
    length)."""
    import equinox as eqx
    import jax

    return eqx.filter_jit(lambda orbit, nu: jax.vmap(orbit.frame)(nu))


def _inertial_variables(traj) -> dict:
    """The centre of mass's inertial position and velocity (the Keplerian orbit at the saved true
    anomalies, ``Orbit.frame``) and the body's attitude relative to the inertial frame, a block
    of saves at a time."""
    nu = np.asarray(traj.true_anomaly, dtype=float)
    dcm = np.asarray(traj.dcm, dtype=float)
    n = len(nu)
    block = INERTIAL_BLOCK if n > INERTIAL_BLOCK else max(64, 1 << (n - 1).bit_length())
    r, v, quat = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4))
    for start in range(0, n, block):
        part = nu[start : start + block]
        m = len(part)
        padded = np.concatenate([part, np.repeat(part[-1:], block - m)])
        rb, vb, zb = (np.asarray(a, dtype=float)[:m] for a in _frames()(traj.orbit, padded))
        r[start : start + m], v[start : start + m] = rb, vb
        # v_body = C v_orbital, v_orbital = z^T v_eci: C_eci = C z^T (body axes i, ECI axes J).
        c_eci = np.einsum("tij,tJj->tiJ", dcm[start : start + m], zb)
        quat[start : start + m] = quat_from_dcm(c_eci)
    # The same rotation as q and -q: keep the sign continuous along the run.
    flips = np.cumprod(np.where(np.sum(quat[1:] * quat[:-1], axis=1) < 0, -1.0, 1.0))
    quat[1:] *= flips[:, None]
    return {
        "position_eci": (
            ("time", "eci_axis"),
            r,
            {
                "units": "m",
                "long_name": "position of the centre of mass, ECI axes (Keplerian orbit)",
            },
        ),
        "velocity_eci": (
            ("time", "eci_axis"),
            v,
            {
                "units": "m/s",
                "long_name": "inertial velocity of the centre of mass, ECI axes",
            },
        ),
        "quaternion_eci": (
            ("time", "quaternion_component"),
            quat,
            {
                "units": "1",
                "long_name": "attitude quaternion (scalar first), ECI frame to body frame: "
                "C_eci = C(q), v_body = C_eci v_eci",
            },
        ),
    }


def _epoch_of(config_toml: str):
    """The ``[orbit] epoch`` of a configuration text (an aware UTC datetime), or None."""
    import tomllib

    from ._config import parse_epoch

    try:
        text = tomllib.loads(config_toml).get("orbit", {}).get("epoch")
    except tomllib.TOMLDecodeError:
        return None
    return None if text is None else parse_epoch(text)


_COORDINATE_NAMES = {
    "quaternion_component": "quaternion component (q0 scalar)",
    "body_axis": "body axis",
    "orbital_axis": "orbital-frame axis (z1 along track, z2 orbit normal, z3 radial)",
    "eci_axis": "inertial (ECI) axis",
    "boom": "boom number",
    "modal_boom": "boom of the modal coordinate",
    "modal_plane": "bending plane of the modal coordinate",
    "modal_index": "mode number within its boom and plane",
    "bending_plane": "bending plane",
}


def _label_coordinates(coords: dict) -> None:
    """CF attributes of the label coordinates: a long_name each, units "1" on the numeric ones
    (text labels have no units)."""
    for name, long_name in _COORDINATE_NAMES.items():
        if name not in coords:
            continue
        dim, values = coords[name][:2]
        attrs = {"long_name": long_name}
        if np.asarray(values).dtype.kind in "iuf":
            attrs["units"] = "1"
        coords[name] = (dim, values, attrs)


def _aux_variables(traj, config_toml: str) -> dict:
    """Named variables for the loads' auxiliary states, when the configuration's model tables say
    which load owns which columns of ``traj.aux`` (only ``[thermal]`` has named states so far)."""
    aux = np.asarray(traj.aux, dtype=float)
    if aux.ndim != 2 or aux.shape[1] == 0 or "[thermal]" not in config_toml:
        return {}
    import tomllib

    from .._physics._thermal import ThermalBending
    from ._config import parse_config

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


def _netcdf_bytes(ds: xr.Dataset):
    """`ds` as the bytes of a netCDF-4 file (h5netcdf engine), rendered in memory: HDF5 never
    writes to the disk itself (on a full disk it used to crash the process)."""
    return ds.to_netcdf(None, engine=ENGINE)


def save_results(ds: xr.Dataset, path: str | Path) -> None:
    """Write a results dataset to a netCDF-4 file (h5netcdf engine), atomically: a kill at any
    instant leaves the old file or the complete new one (``flexsat._interface._files.atomic_output``).

    **Raises:** ``flexsat._interface._files.WriteError`` (an ``OSError``) naming the file and
    the cause (a full disk, say); the previous file is kept.
    """
    write_bytes(path, _netcdf_bytes(ds))


# The series every results file holds (``load_results`` requires them) and the figures plot.
RESULT_SERIES = ("pitch", "yaw", "roll", "tip_deflection")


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
    missing = [v for v in RESULT_SERIES if v not in ds]
    if missing:
        raise ValueError(f"{path}: not a flexsat results file (no {', '.join(missing)})")
    return ds


def require_plottable(ds: xr.Dataset, path: str | Path) -> None:
    """Refuse (``ValueError``, one line naming the file) a results dataset whose plotted series
    (pitch, yaw, roll, the tip deflection) hold no finite value at all: its figure would be
    blank. A series with some finite values plots, with gaps where the values are not."""
    empty = [n for n in RESULT_SERIES if not np.isfinite(np.asarray(ds[n].values)).any()]
    if len(empty) == len(RESULT_SERIES):
        raise ValueError(
            f"{path}: {', '.join(empty)} hold no finite value (all NaN or infinite): nothing to plot"
        )


register("trajectory.to_xarray", trajectory_to_dataset)


def run_labels(paths) -> list[str]:
    """Labels of results files for a comparison: their names without the suffix (``a.nc`` ->
    ``a``), or the paths as given where two names would be the same."""
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    return [str(p) for p in paths]


# The JSON documents flexsat writes: their schema names (docs/outputs.md describes each).
JSON_SCHEMAS = {
    "modes": "flexsat-modes-1",
    "sensitivity": "flexsat-sensitivity-1",
    "fit": "flexsat-fit-1",
    "design": "flexsat-design-1",
    "stability": "flexsat-stability-1",
    "report": "flexsat-report-1",
}


def json_document(kind: str, data: dict) -> dict:
    """A result's ``as_dict()`` with the header every flexsat JSON document opens with:
    `schema` (``"flexsat-KIND-1"``, ``JSON_SCHEMAS``), `flexsat_version`, then the data, whose
    `units` table ({key: unit}) is required (``"1"``: dimensionless).

    **Raises:** ``ValueError`` for an unknown kind; ``KeyError`` if `data` has no `units`.
    """
    if kind not in JSON_SCHEMAS:
        raise ValueError(f"json kind {kind!r}: must be one of {', '.join(JSON_SCHEMAS)}")
    if "units" not in data:
        raise KeyError(f"{kind}: a JSON document needs its 'units' table")
    return {"schema": JSON_SCHEMAS[kind], "flexsat_version": __version__, **data}


def dumps_json(kind: str, data: dict, indent: int | None = None) -> str:
    """``json_document(kind, data)`` as JSON text (NaN and infinities become null)."""
    return json.dumps(_finite_or_none(json_document(kind, data)), indent=indent)


def _finite_or_none(x):
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def write_json(
    data: dict, path: str | Path, indent: int | None = 2, kind: str | None = None
) -> Path:
    """Write a JSON document (a result's ``as_dict()``) with a final newline, atomically; with
    `kind`, under the common header of ``json_document``."""
    text = dumps_json(kind, data, indent) if kind else json.dumps(data, indent=indent)
    return write_text(path, text + "\n")


def stability_map_to_dataset(result) -> xr.Dataset:
    """A ``StabilityMap`` as an ``xarray.Dataset``: one dimension per parameter (coordinates with
    units), `max_real_part` (rad/s), `min_damping`, `stable` and `status` (CF flags)."""
    dims = tuple(result.names)
    coords = {
        name: (name, np.asarray(v), {"units": parameter_units(name), "long_name": name})
        for name, v in zip(result.names, result.values)
    }
    flags = {
        "flag_values": np.arange(len(STATUS_NAMES), dtype=np.int8),
        "flag_meanings": " ".join(n.replace(" ", "_") for n in STATUS_NAMES),
    }
    ds = xr.Dataset(
        {
            "max_real_part": (dims, result.max_real_part, {"units": "rad/s"}),
            "min_damping": (dims, result.min_damping, {"units": "1"}),
            "stable": (dims, result.stable.astype(np.int8)),
            "status": (dims, result.status.astype(np.int8), flags),
        },
        coords=coords,
        attrs={
            "orbital_rate_rad_s": result.orbital_rate,
            "tol": result.tol,
            "orientation": result.orientation,
        },
    )
    return ds


register("stability_map.to_xarray", stability_map_to_dataset)


def save_stability_map(result, path: str | Path) -> Path:
    """Write a ``StabilityMap``: JSON for ``.json``, else NetCDF-4 (atomically, both)."""
    path = Path(path)
    if path.suffix == ".json":
        write_json(result.as_dict(), path, indent=None, kind="stability")
    else:
        write_bytes(path, _netcdf_bytes(result.to_xarray()))
    return path


__all__ = [
    "ENGINE",
    "stability_map_to_dataset",
    "JSON_SCHEMAS",
    "dumps_json",
    "json_document",
    "load_linear_model",
    "linear_model_format",
    "linear_model_dict",
    "save_linear_model",
    "load_results",
    "run_labels",
    "save_results",
    "save_stability_map",
    "trajectory_to_dataset",
    "write_json",
]
