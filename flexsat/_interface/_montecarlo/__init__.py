"""Batched Monte Carlo dispersion runs: the runner (chunks, a crash-safe store, Dask scale-out).

A run is a ``Config`` with a ``[montecarlo]`` table (``flexsat._studies._sampling``). Its samples
are cut into chunks of ``chunk_size``; each chunk is one call of one compiled program
(``flexsat._studies._montecarlo_kernel``): ``flexsat.solve`` vmapped over the stacked
``Satellite``, ``Orbit`` and ``InitialConditions`` of its samples (the last chunk is padded to
the same shape, so a run compiles once per process). A model that no dispersion touches (the satellite of a
study of initial states and orbits, say) is passed once instead of stacked, which makes the
force evaluation's matrix products act on the whole chunk at once. Memory is bounded by the
chunk size. Each sample gives:

- summaries: `max_pointing_error`, `rms_pointing_error` (rad; the pointing error is the angle
  between the body axis that is nominally along the local vertical and the local vertical),
  `max_tip_deflection` (m, the largest tip displacement of either boom), `final_libration_amplitude`
  (rad, the largest pointing error over the final window of the run), `captured` (the run
  succeeded and the final libration amplitude is below ``capture_threshold``; otherwise the
  satellite tumbled), `num_steps`, `t_reached` (s, the last save reached);
- `result` (``RESULT_CODES``; 0 success) and `failure` (the reason, "" on success): a sample whose
  integration fails, or whose drawn parameters are out of range, is recorded and the run goes on;
- optionally a coarse time series (`pointing_error`, `pitch`, `yaw`, `roll`,
  `max_tip_deflection_norm`: the larger boom's tip displacement at each save, m) on
  ``series_saves`` of the solver's save times; `tip_deflection`, its old name, is written too
  for one release (and read as the new name from older stores).

Summaries are computed on the ``[simulation]`` save grid (``saves`` points), inside the compiled
program, so only the summaries and the coarse series leave it.

Chunks are pure functions of (configuration, chunk index): they run in this process, on a local
process pool (``workers=K``, a Dask ``LocalCluster``) or on a Dask cluster (``scheduler=ADDRESS``);
results are written by the caller into the store (``flexsat._interface._store``) chunk by
chunk, under the store's lock (one writer at a time). A run started again on the same store
verifies it (each done chunk's files against the sizes and hashes its marker recorded),
recomputes the damaged chunks and skips the intact ones; ``open_monte_carlo`` (``flexsat report``) refuses a damaged
store in one line rather than read fill values or codec errors.

Modules, each building on those before it: ``_build`` (a run and its samples' models),
``_chunks`` (computing a chunk), ``_plan`` (the step plan and its probe; ``run_chunk``),
``_layout`` (the run's store: schema, creation, check, repair), ``_open`` (a store opened for
reading), ``_executors`` (this process or Dask), ``_run`` (``monte_carlo``).
"""

from ._build import (
    MonteCarloRun as MonteCarloRun,
    dispersed_models as dispersed_models,
    draw_samples as draw_samples,
    prepare as prepare,
)
from ._open import open_monte_carlo as open_monte_carlo
from ._plan import StepPlan as StepPlan, run_chunk as run_chunk, step_plan as step_plan
from ._run import monte_carlo as monte_carlo
