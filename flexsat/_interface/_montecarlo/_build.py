"""Building a Monte Carlo run: the run of a configuration (``prepare``) and the models of its
samples (their dispersed values turned into satellites, orbits and initial states).
"""

from __future__ import annotations

import dataclasses
import functools
import tomllib

import numpy as np

from ..._numerics._parameters import BY_TOML_KEY, set_parameters
from ..._studies._montecarlo_kernel import stack
from ..._studies._sampling import DISPERSIBLE, MonteCarloSettings
from .._config import Config, parse_config
from .._messages import flat


@dataclasses.dataclass(frozen=True)
class MonteCarloRun:
    """Everything a chunk needs, built once per process from the configuration text."""

    config: Config
    settings: MonteCarloSettings
    nominal: dict
    ts: np.ndarray
    series_index: np.ndarray
    final_mask: np.ndarray

    @property
    def shared_models(self) -> tuple[bool, bool]:
        """Whether the satellite and the orbit are the same for every sample (no dispersion
        touches them): then a chunk passes them once instead of stacked per sample."""
        models = {DISPERSIBLE[d.path][0] for d in self.settings.dispersions}
        return "satellite" not in models, "orbit" not in models

    @property
    def n_chunks(self) -> int:
        return -(-self.settings.samples // self.settings.chunk_size)

    def chunk_range(self, chunk: int) -> tuple[int, int]:
        start = chunk * self.settings.chunk_size
        return start, min(start + self.settings.chunk_size, self.settings.samples)


def _nominal_values(cfg) -> dict[str, np.ndarray]:
    model = (cfg.satellite, cfg.orbit, cfg.initial)
    return {path: np.asarray(BY_TOML_KEY[path].value(model), dtype=float) for path in DISPERSIBLE}


@functools.lru_cache(maxsize=8)
def prepare(config_toml: str) -> MonteCarloRun:
    """The run of a configuration (TOML text with a ``[montecarlo]`` table); cached per process.

    **Raises:** ``ValueError`` if the configuration is invalid or has no ``[montecarlo]`` table,
    or a distribution's parameters do not fit the shape of the parameter they disperse.
    """
    cfg = parse_config(tomllib.loads(config_toml))
    if cfg.montecarlo is None:
        raise ValueError("config: a Monte Carlo run needs a [montecarlo] table")
    settings = cfg.montecarlo
    nominal = _nominal_values(cfg)
    for d in settings.dispersions:
        if BY_TOML_KEY[d.path].needs_root_springs and not cfg.satellite.booms.root_springs:
            raise ValueError(
                f"montecarlo.dispersions.{d.path}: the booms of this configuration are clamped; "
                "give booms.root_stiffness (rotational root springs) to disperse it"
            )
        shape = nominal[d.path].shape
        for k, v in d.params:
            try:
                np.broadcast_to(np.asarray(v), shape)
            except ValueError:
                raise ValueError(
                    f"montecarlo.dispersions.{d.path}.{k} = {v}: must be a number or have "
                    f"{shape[0] if shape else 1} entries (the shape of {d.path})"
                ) from None
    duration = cfg.total_duration_s
    ts = np.linspace(0.0, duration, cfg.saves)
    if settings.series_saves:
        series_index = np.unique(np.round(np.linspace(0, cfg.saves - 1, settings.series_saves)))
        series_index = series_index.astype(np.int64)
    else:
        series_index = np.zeros(0, np.int64)
    final_mask = ts >= (1.0 - settings.final_window) * duration - 1e-9 * duration
    return MonteCarloRun(cfg, settings, nominal, ts, series_index, final_mask)


def dispersed_models(run: MonteCarloRun, values: dict[str, np.ndarray]):
    """The (satellite, orbit, initial) of one sample's dispersed values (path -> value).

    **Raises:** ``ValueError`` (the models' own one-line message) if a value is out of range.
    """
    cfg = run.config
    values = {BY_TOML_KEY[path].name: value for path, value in values.items()}
    return set_parameters((cfg.satellite, cfg.orbit, cfg.initial), values)


def draw_samples(config_toml: str, indices) -> dict[str, np.ndarray]:
    """The dispersed parameter values of samples `indices` (path -> (len, *shape) array)."""
    run = prepare(config_toml)
    return run.settings.draw(run.nominal, indices)


def _chunk_models(run: MonteCarloRun, values: dict[str, np.ndarray], n: int):
    """The stacked (or shared) models of `n` samples' dispersed `values`, padded to the chunk
    size with copies of the last one (one compiled program per run), and {row: reason} of the
    samples whose values are out of the model's range (integrated at the nominal values)."""
    models, invalid = [], {}
    fallback = dispersed_models(run, {p: run.nominal[p] for p in values})
    for k in range(n):
        try:
            models.append(dispersed_models(run, {p: v[k] for p, v in values.items()}))
        except ValueError as err:
            invalid[k] = flat(err)
            models.append(fallback)
    models += [models[-1]] * (run.settings.chunk_size - len(models))
    sats, orbits, ics = zip(*models)
    # Models no dispersion touches are passed once rather than stacked (see solve_batch).
    shared = run.shared_models
    sats = fallback[0] if shared[0] else stack(sats)
    orbits = fallback[1] if shared[1] else stack(orbits)
    return (sats, orbits, stack(ics)), invalid


__all__ = ["MonteCarloRun", "dispersed_models", "draw_samples", "prepare"]
