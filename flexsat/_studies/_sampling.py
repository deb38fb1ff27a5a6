"""Monte Carlo settings and sampling: the ``[montecarlo]`` table and its dispersions.

A dispersion names a parameter by its TOML path (``booms.tip_mass``, ``attitude.rates``,
``orbit.eccentricity``...) and gives it a distribution; every component of a vector parameter is
drawn independently. Each sample's values depend only on (seed, sample index, parameter path):
the random stream of sample i and path p is ``PCG64(SeedSequence(seed, spawn_key=(i, crc32(p))))``,
so the same seed gives the same samples on any machine, in any chunking and in any order, and
adding a dispersion does not change the values drawn for the others.

Distributions (parameters scalars, or lists of the parameter's shape):

- ``normal``: `mean`, `std`;
- ``truncated_normal``: `mean`, `std`, `low` and/or `high` (inverse-CDF sampling);
- ``uniform``: `low`, `high`;
- ``lognormal``: `median`, `sigma` (the standard deviation of the logarithm).

Values are absolute (they replace the nominal value). Units are those of the parameter (SI, rad).
This module is numpy only; ``flexsat._interface._montecarlo`` runs the samples.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from statistics import NormalDist
from typing import Any

import numpy as np

from .._numerics._parameters import REGISTRY
from .._numerics._settings import TOML_INTEGERS, check_int
from .._physics._checks import toml_key

# TOML path -> (model, field) of the parameter it disperses (from the one registry).
DISPERSIBLE: dict[str, tuple[str, str]] = {p.toml: (p.model, p.field) for p in REGISTRY.values()}

_DIST_PARAMS = {
    "normal": (("mean", "std"), ()),
    "truncated_normal": (("mean", "std"), ("low", "high")),
    "uniform": (("low", "high"), ()),
    "lognormal": (("median", "sigma"), ()),
}

# key: (kind, default); kinds as in flexsat.config
_MC_KEYS: dict[str, tuple[str, Any]] = {
    "samples": ("int", 100),
    "seed": ("int", 0),
    "chunk_size": ("int", 32),
    "series_saves": ("int", 101),
    "capture_threshold": ("number", 0.5),
    "final_window": ("number", 0.25),
    "step": ("str", "auto"),
}
STEP_MODES = ("auto", "fixed", "adaptive")

MONTECARLO_TOML_EXAMPLE = """\
[montecarlo]                    # optional: `flexsat montecarlo` (a dispersion study)
samples = 1000                  # number of samples (integer, 1 to 1000000)
seed = 0                        # random seed (integer >= 0): samples depend on (seed, index, path) only
chunk_size = 32                 # samples per vmapped chunk (integer >= 1); memory grows with it
series_saves = 101              # coarse time series kept per sample (integer >= 0; 0: summaries only)
capture_threshold = 0.5         # rad, > 0: captured = final libration amplitude below this
final_window = 0.25             # fraction of the run, in (0, 1], at its end, for the final amplitude
step = "auto"                   # "fixed" (equal steps chosen and checked from the first chunk), "adaptive", or "auto" (fixed with exprk4)

[montecarlo.dispersions]        # TOML path = {distribution, parameters}; values absolute
"booms.tip_mass" = { distribution = "truncated_normal", mean = 5.0, std = 0.25, low = 0.0 }
"booms.log_decrement" = { distribution = "lognormal", median = 0.03, sigma = 0.3 }
"attitude.rates" = { distribution = "normal", mean = 0.0, std = 1e-4 }
"orbit.eccentricity" = { distribution = "uniform", low = 0.0, high = 0.01 }
"""
_INT_MIN = {"samples": 1, "seed": 0, "chunk_size": 1, "series_saves": 0}
# The largest study a store is made for. Every sample has a row in the store and in memory once
# `flexsat report` loads it (flexsat._interface._montecarlo._layout: the sample index, 5 float64
# summaries, captured, result, num_steps, failure and the dispersed values, about 100 B, plus
# 6 float64 series of series_saves points, 4.8 KB at the default 101), and the store's skeleton
# holds the whole sample coordinate (np.arange(samples)) before the first chunk runs. 10**6
# samples are about 100 MB of rows (5 GB with the default series) and 31,250 chunks of 32, about
# 7 hours at the measured 42 samples/s (docs/studies/montecarlo.md). 10**9 took the process past
# 6 GB before any store existed (the coordinate alone is 8 GB) and would need 100 GB of rows.
_INT_MAX = {"samples": 10**6}


def is_number(v) -> bool:
    """Whether a TOML value is a number (an integer or a float, never a bool): the one test of
    the configuration's tables (``_interface._schema``) and of ``[montecarlo]``."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@dataclasses.dataclass(frozen=True)
class Dispersion:
    """One dispersed parameter: its TOML `path`, `distribution` name and parameters."""

    path: str
    distribution: str
    params: tuple[tuple[str, Any], ...]

    def param(self, name, default=None):
        return dict(self.params).get(name, default)

    def draw(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """One draw of the parameter (shape `shape`) from `rng`."""
        p = {k: np.broadcast_to(np.asarray(v, float), shape) for k, v in self.params}
        if self.distribution == "normal":
            return p["mean"] + p["std"] * rng.standard_normal(shape)
        if self.distribution == "uniform":
            return p["low"] + (p["high"] - p["low"]) * rng.random(shape)
        if self.distribution == "lognormal":
            return p["median"] * np.exp(p["sigma"] * rng.standard_normal(shape))
        u = rng.random(shape)
        low = p.get("low", np.full(shape, -np.inf))
        high = p.get("high", np.full(shape, np.inf))
        out = np.empty(shape)
        for idx in np.ndindex(shape):
            out[idx] = _truncated_normal(
                float(p["mean"][idx]),
                float(p["std"][idx]),
                float(low[idx]),
                float(high[idx]),
                u[idx],
            )
        return out


def _truncated_normal(mean, std, low, high, u) -> float:
    """Inverse-CDF draw; mirrored so both bounds never sit in the upper tail (no cancellation)."""
    a, b = (low - mean) / std, (high - mean) / std
    sign = 1.0
    if a > 0:  # sample -x from the mirrored interval, where the CDF values are small
        a, b, sign = -b, -a, -1.0
    nd = NormalDist()
    fa = 0.0 if a == -math.inf else nd.cdf(a)
    fb = 1.0 if b == math.inf else nd.cdf(b)
    f = min(max(fa + u * (fb - fa), 1e-300), 1.0 - 1e-16)
    z = min(max(nd.inv_cdf(f), a), b)
    return mean + std * sign * z


@dataclasses.dataclass(frozen=True)
class MonteCarloSettings:
    """The ``[montecarlo]`` table.

    **Fields:**

    - `samples`: number of samples (>= 1, at most 10**6: the rows of a larger study would not
      fit in memory); `seed`: the random seed (>= 0).
    - `chunk_size`: samples per vmapped chunk (>= 1): one compiled program per chunk size,
      memory proportional to it. Default 32: on a CPU the per-sample cost is lowest at 16-32
      (larger chunks fall out of cache; see the Monte Carlo benchmark).
    - `series_saves`: points of the coarse time series kept per sample (0: none, else >= 2).
    - `capture_threshold`: (rad) a sample is *captured* when its pointing error stays below
      this over the final window of the run; otherwise it *tumbled*.
    - `final_window`: the fraction (0, 1] of the run at its end over which the final libration
      amplitude (max pointing error) is taken.
    - `step`: ``"fixed"``: every sample takes the same number of equal steps, chosen once per
      study from a probe sample and checked sample by sample (``monte_carlo``:
      samples whose local errors exceed the probe's are integrated again adaptively);
      ``"adaptive"``: the PID controller's steps per sample; ``"auto"`` (default): fixed with
      the exponential integrator (``simulation.solver = "exprk4"``), adaptive otherwise.
    - `dispersions`: the ``Dispersion`` of each dispersed parameter, in path order.
    """

    samples: int = 100
    seed: int = 0
    chunk_size: int = 32
    series_saves: int = 101
    capture_threshold: float = 0.5
    final_window: float = 0.25
    step: str = "auto"
    dispersions: tuple[Dispersion, ...] = ()

    def to_table(self) -> dict:
        """The settings as a TOML table (what ``parse_montecarlo`` reads)."""
        table: dict[str, Any] = {k: getattr(self, k) for k in _MC_KEYS}
        table["dispersions"] = {
            d.path: {"distribution": d.distribution, **dict(d.params)} for d in self.dispersions
        }
        return table

    def draw(self, nominal: dict[str, np.ndarray], indices) -> dict[str, np.ndarray]:
        """The dispersed values of samples `indices`.

        **Arguments:** `nominal`: path -> nominal value (gives each parameter's shape);
        `indices`: sample indices (any order, any subset).

        **Returns:** path -> array (len(indices), *shape).
        """
        indices = np.asarray(indices, dtype=np.int64)
        out = {}
        for d in self.dispersions:
            shape = np.shape(nominal[d.path])
            salt = zlib.crc32(d.path.encode())
            values = np.empty((len(indices), *shape))
            for k, i in enumerate(indices):
                ss = np.random.SeedSequence(self.seed, spawn_key=(int(i), salt))
                values[k] = d.draw(np.random.Generator(np.random.PCG64(ss)), shape)
            out[d.path] = values
        return out


def _number_or_list(name, v):
    if is_number(v):
        return float(v)
    if isinstance(v, list) and v and all(is_number(x) for x in v):
        return [float(x) for x in v]
    raise ValueError(f"{name} = {v!r}: must be a number or a list of numbers")


def _parse_dispersion(path: str, body) -> Dispersion:
    # The path's parts as TOML keys: bare where they can be, so one line whatever the keys.
    name = "montecarlo.dispersions." + ".".join(toml_key(part) for part in path.split("."))
    if path not in DISPERSIBLE:
        raise ValueError(
            f"{name}: cannot disperse {path!r}; dispersible parameters: {', '.join(DISPERSIBLE)}"
        )
    if not isinstance(body, dict):
        raise ValueError(  # noqa: TRY004 - bad input, like any other (as in flexsat.config)
            f'{name} = {body!r}: must be a table, e.g. {{ distribution = "normal", mean = 1.0, '
            "std = 0.1 }"
        )
    dist = body.get("distribution")
    if not isinstance(dist, str) or dist not in _DIST_PARAMS:
        raise ValueError(
            f"{name}.distribution = {dist!r}: must be one of {', '.join(_DIST_PARAMS)}"
        )
    required, optional = _DIST_PARAMS[dist]
    for key in body:
        if key != "distribution" and key not in required + optional:
            raise ValueError(
                f"{name}.{toml_key(key)}: unknown key for a {dist} distribution; keys: "
                f"{', '.join(required + optional)}"
            )
    for key in required:
        if key not in body:
            raise ValueError(f"{name}: a {dist} distribution needs {key}")
    params = {k: _number_or_list(f"{name}.{k}", body[k]) for k in required + optional if k in body}
    arr = {k: np.asarray(v) for k, v in params.items()}
    if not all(np.all(np.isfinite(v)) for v in arr.values()):
        raise ValueError(f"{name}: distribution parameters must be finite")
    for k in ("std", "sigma"):
        if k in arr and np.any(arr[k] <= 0):
            raise ValueError(f"{name}.{k} = {params[k]}: must be > 0")
    if "median" in arr and np.any(arr["median"] <= 0):
        raise ValueError(f"{name}.median = {params['median']}: must be > 0")
    if dist == "truncated_normal" and "low" not in arr and "high" not in arr:
        raise ValueError(f"{name}: a truncated_normal distribution needs low and/or high")
    if "low" in arr and "high" in arr:
        strict = dist == "truncated_normal"
        try:
            ok = np.all(arr["low"] < arr["high"]) if strict else np.all(arr["low"] <= arr["high"])
        except ValueError:
            ok = True  # shapes are checked against the parameter when the run starts
        if not ok:
            raise ValueError(f"{name}: low must be {'<' if strict else '<='} high")
    return Dispersion(path, dist, tuple(params.items()))


def parse_montecarlo(table) -> MonteCarloSettings:
    """The ``[montecarlo]`` table as ``MonteCarloSettings``.

    **Raises:** ``ValueError`` naming the offending ``montecarlo.*`` field.
    """
    if not isinstance(table, dict):
        raise ValueError(f"config: montecarlo must be a table [montecarlo], got {table!r}")  # noqa: TRY004
    for key in table:
        if key not in _MC_KEYS and key != "dispersions":
            raise ValueError(
                f"montecarlo.{toml_key(key)}: unknown key; allowed keys in [montecarlo]: "
                f"{', '.join([*_MC_KEYS, 'dispersions'])}"
            )
    values: dict[str, Any] = {}
    for key, (kind, default) in _MC_KEYS.items():
        v = table.get(key, default)
        if kind == "int":
            check_int(f"montecarlo.{key}", v, _INT_MIN[key], TOML_INTEGERS)
            if key in _INT_MAX and v > _INT_MAX[key]:
                raise ValueError(f"montecarlo.{key} = {v!r}: must be <= {_INT_MAX[key]}")
        elif kind == "str":
            if v not in STEP_MODES:
                raise ValueError(
                    f"montecarlo.{key} = {v!r}: must be one of {', '.join(STEP_MODES)}"
                )
        elif not is_number(v) or not math.isfinite(v):
            raise ValueError(f"montecarlo.{key} = {v!r}: must be a number")
        values[key] = float(v) if kind == "number" else v
    if values["series_saves"] == 1:
        raise ValueError("montecarlo.series_saves = 1: must be 0 (no time series) or >= 2")
    if not values["capture_threshold"] > 0:
        raise ValueError(
            f"montecarlo.capture_threshold = {values['capture_threshold']!r}: must be > 0"
        )
    if not 0 < values["final_window"] <= 1:
        raise ValueError(f"montecarlo.final_window = {values['final_window']!r}: must be in (0, 1]")
    disp = table.get("dispersions", {})
    if not isinstance(disp, dict):
        raise ValueError(f"montecarlo.dispersions = {disp!r}: must be a table")  # noqa: TRY004
    flat: dict[str, Any] = {}

    def _flatten(prefix, body):
        # `booms.tip_mass = {...}` unquoted in TOML reads as {"booms": {"tip_mass": {...}}}.
        for key, value in body.items():
            path = f"{prefix}.{key}" if prefix else key
            if isinstance(value, dict) and "distribution" not in value and path not in DISPERSIBLE:
                _flatten(path, value)
            else:
                flat[path] = value

    _flatten("", disp)
    dispersions = tuple(_parse_dispersion(p, flat[p]) for p in sorted(flat))
    return MonteCarloSettings(**values, dispersions=dispersions)


__all__ = ["DISPERSIBLE", "Dispersion", "MonteCarloSettings", "is_number", "parse_montecarlo"]
