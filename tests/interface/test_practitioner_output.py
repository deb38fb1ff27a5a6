"""What a practitioner reads: figures, terminal summaries and progress say one unit per quantity,
show the observables, mean what their labels say, and inform rather than alarm.

Every test here is cheap: synthetic inputs where the output's form is what is checked, and the
smallest model runs where a real run is needed.
"""

import numpy as np
import pytest
from helpers import SHORT_TOML
from matplotlib.image import imread

from flexsat._studies._fit import observations
from flexsat.plots import fit_figure, plot_fit

T = np.linspace(0.0, 300.0, 31)
TIMES = np.linspace(0.0, 300.0, 121)


def _observables(t, scale=1.0):
    """Every observable a fit may use (n = 1: 4 modal coordinates), on `t`."""
    s = scale * np.sin(t / 40.0)
    tip = np.zeros((len(t), 2, 3))
    tip[:, 0, 0], tip[:, 1, 0], tip[:, 0, 1], tip[:, 1, 1] = 1e-3 * s, -1e-3 * s, 4e-4 * s, 4e-4 * s
    return {
        "pitch": 0.01 * s,
        "yaw": 0.002 * s,
        "roll": 0.003 * s,
        "omega": 1e-4 * np.stack([s, s, s], axis=1),
        "modal_q": 1e-3 * np.stack([s] * 4, axis=1),
        "modal_qdot": 1e-5 * np.stack([s] * 4, axis=1),
        "tip_deflection": tip,
    }


@pytest.fixture(scope="module")
def fit_inputs():
    obs = observations(T, _observables(T), n_coordinates=4)
    curves = {"initial guess": _observables(TIMES, 1.1), "fit": _observables(TIMES)}
    return obs, curves, _observables(T)


def test_fit_figure_shows_observables_with_residuals_in_display_units(fit_inputs, tmp_path):
    obs, curves, at_data = fit_inputs
    fig = fit_figure(obs, curves, TIMES, at_data)
    labels = [ax.get_ylabel() for ax in fig.axes]
    # Four observables, each over its residual panel; no internal state drawn.
    assert labels == [
        "pitch (deg)",
        "data - fit (deg)",
        "yaw (deg)",
        "data - fit (deg)",
        "roll (deg)",
        "data - fit (deg)",
        "tip deflection (mm)",
        "data - fit (mm)",
    ]
    assert "modal_q" in fig.axes[0].get_title()  # named as fitted, not drawn
    # The tip panel's values are mm (boom 1 x1's data peak is 1e-3 m), and its residuals zero.
    tip, tip_res = fig.axes[6], fig.axes[7]
    data = [x for x in tip.get_lines() if x.get_marker() == "." and len(x.get_xdata())]
    assert max(np.max(np.abs(x.get_ydata())) for x in data) == pytest.approx(1.0, rel=0.01)
    assert all(np.allclose(x.get_ydata(), 0.0) for x in tip_res.get_lines()[:-1])
    # The initial guess: its own style, drawn over the fit.
    pitch = {x.get_label(): x for x in fig.axes[0].get_lines()}
    guess, fitted = pitch["initial guess"], pitch["fit"]
    assert guess.get_linestyle() != fitted.get_linestyle()
    assert guess.get_zorder() > fitted.get_zorder() and guess.get_alpha() < 1.0
    # A sane size: the PNG as written.
    png = plot_fit(obs, curves, TIMES, tmp_path / "fit.png", at_data)
    height, width = imread(png).shape[:2]
    assert height <= 1600 and width <= 1600




@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """``flexsat simulate`` in process on the shortest run: its stdout, its outputs, and the
    seconds the call took as measured around it."""
    import contextlib
    import io
    import time

    from flexsat.cli import main

    out = tmp_path_factory.mktemp("simulate")
    (out / "short.toml").write_text(SHORT_TOML)
    argv = ["simulate", str(out / "short.toml"), "--out", str(out / "r.nc")]
    argv += ["--plot", str(out / "r.png"), "--no-progress"]
    stdout = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(stdout):
        status = main(argv)
    seconds = time.perf_counter() - start
    assert status == 0
    return stdout.getvalue(), out / "r.nc", seconds


def _line(text: str, start: str) -> str:
    (line,) = [x for x in text.splitlines() if x.startswith(start)]
    return line


@pytest.mark.verify
def test_simulate_summary_gives_tip_deflection_in_the_plots_unit(simulated):
    from flexsat.io import load_results
    from flexsat.plots import trajectory_figure

    text, nc, _ = simulated
    ds = load_results(nc)
    value, unit = _line(text, "max |tip deflection|").split()[-2:]
    tip_axis = trajectory_figure(ds).axes[1].get_ylabel()
    assert unit == "mm" and tip_axis == "tip deflection (mm)"
    assert ds["tip_deflection"].attrs["units"] == "m"  # the file keeps SI, and says so
    largest = np.max(np.linalg.norm(ds["tip_deflection"].values, axis=-1))
    assert float(value) == pytest.approx(1e3 * largest, rel=1e-3)  # printed to 4 digits


def test_simulate_wall_time_is_the_whole_command(simulated):
    text, _, seconds = simulated
    line = _line(text, "wall time")
    reported = float(line.split()[2])
    # The whole call, measured around main(): only the print after the clock is read is left
    # out (a few ms; 5% leaves room for a slow machine). The line rounds to 0.01 s.
    digits = line.split()[2].split(".")[-1]
    half_unit = 0.5 * 10.0 ** -len(digits)
    assert 0.95 * seconds - half_unit <= reported <= seconds + half_unit
    assert "whole command" in line and "compilation included" not in line


def _monte_carlo_dataset(n=3):
    """A finished Monte Carlo store's dataset, as ``open_monte_carlo`` gives it (n samples)."""
    import xarray as xr

    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 600.0, 5)
    sample = ("sample",)
    return xr.Dataset(
        {
            "result": (sample, np.zeros(n, int)),
            "captured": (sample, np.ones(n, bool)),
            "failure": (sample, np.array([""] * n, dtype=object)),
            "max_pointing_error": (sample, 0.01 + 0.001 * rng.random(n)),
            "rms_pointing_error": (sample, 0.005 + 0.001 * rng.random(n)),
            "final_libration_amplitude": (sample, 0.004 + 0.001 * rng.random(n)),
            "max_tip_deflection": (sample, 2e-3 + 1e-4 * rng.random(n)),
            "num_steps": (sample, np.full(n, 100)),
            "pointing_error": (("sample", "time"), 0.01 * rng.random((n, len(t)))),
        },
        coords={"time": t},
        attrs={"samples": n, "orbital_period_s": 6000.0, "capture_threshold_rad": 0.1},
    )


def test_monte_carlo_histograms_count_in_whole_samples(tmp_path, monkeypatch):
    from flexsat._interface import _plots

    figures = []
    save = _plots._save
    monkeypatch.setattr(_plots, "_save", lambda fig, path: (figures.append(fig), save(fig, path)))
    _plots.plot_monte_carlo(_monte_carlo_dataset(), tmp_path / "mc.png")
    (fig,) = figures
    counts = [ax for ax in fig.axes if ax.get_ylabel() == "samples"]
    assert len(counts) == 2
    for ax in counts:  # 3 samples: a default locator would tick 0, 0.25, 0.5, ...
        ticks = ax.get_yticks()
        assert np.allclose(ticks, np.round(ticks)), ticks


def test_monte_carlo_report_prints_tip_deflection_in_mm():
    from flexsat._studies._report import monte_carlo_report, summarize_monte_carlo

    ds = _monte_carlo_dataset()
    row = _line(monte_carlo_report(ds), "max_tip_deflection").split()
    assert row[1] == "mm"
    assert float(row[-1]) == pytest.approx(1e3 * ds["max_tip_deflection"].values.max(), rel=1e-3)
    # The JSON summary (a file) keeps its unit, m, and says so.
    assert summarize_monte_carlo(ds)["statistics"]["max_tip_deflection"]["unit"] == "m"


def _modes_table(tmp_path, capsys, toml: str) -> dict[str, list[str]]:
    """``flexsat modes``'s table: {label of the mode: its row's fields}."""
    from flexsat.cli import main

    path = tmp_path / "modes.toml"
    path.write_text(toml)
    assert main(["modes", str(path)]) == 0
    rows = {}
    for line in capsys.readouterr().out.splitlines():
        fields = line.split()
        if fields and fields[0].isdigit():
            rows.setdefault(" ".join(fields[4:]), fields)
    return rows


def test_modes_prints_unresolved_damping_as_zero(tmp_path, capsys):
    # Without dissipation (no decrement) the eigenvalues' real parts are rounding (~1e-17
    # rad/s): the table says 0, not 1e-13. The booms' decrement gives the libration a real,
    # small damping, in proportion to it: that is kept.
    undamped = _modes_table(tmp_path, capsys, "[booms]\nmodes = 1\nlog_decrement = 0.0\n")
    assert [undamped[lab][3] for lab in ("pitch", "roll/yaw")] == ["0", "0"], undamped
    one = _modes_table(tmp_path, capsys, "[booms]\nmodes = 1\nlog_decrement = 0.03\n")
    two = _modes_table(tmp_path, capsys, "[booms]\nmodes = 1\nlog_decrement = 0.06\n")
    zeta_1, zeta_2 = float(one["pitch"][3]), float(two["pitch"][3])
    assert zeta_1 > 0 and zeta_2 == pytest.approx(2 * zeta_1, rel=0.02)  # printed to 3 digits


def test_trajectory_title_says_the_orientation_in_words(simulated):
    from flexsat.io import load_results
    from flexsat.plots import trajectory_figure

    ds = load_results(simulated[1])
    assert ds.attrs["orientation"] == "along_track"
    title = trajectory_figure(ds).axes[0].get_title()
    assert title == "libration from the nominal attitude (booms vertical, x1 along the track)"


def test_notebooks_are_numbered_alike_in_their_titles_and_the_site_nav():
    import json
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    notebooks = sorted((root / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    assert notebooks
    lines = (root / "mkdocs.yml").read_text().splitlines()
    start = lines.index("  - Notebooks:") + 1
    nav = {}
    for line in lines[start:]:
        found = re.fullmatch(r'\s{6}- "?(.+?)"?: notebooks/(\S+\.ipynb)', line)
        if not found:
            break
        nav[found[2]] = found[1]
    assert sorted(nav) == [p.name for p in notebooks]
    for path in notebooks:
        k = int(path.name[:2])
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
        title = next(c for c in cells if c["cell_type"] == "markdown")["source"][0]
        assert title.startswith(f"# {k}. "), (path.name, title)
        assert nav[path.name].startswith(f"{k}. "), (path.name, nav[path.name])


@pytest.fixture
def terminal(monkeypatch, capsys):
    """stderr taken for a terminal (progress draws its tqdm bar); what it shows, as a function."""
    from flexsat._numerics import _progress

    monkeypatch.setattr(_progress, "stderr_is_terminal", lambda: True)
    return lambda: capsys.readouterr().err


def _left_s(bar) -> float:
    """The time left (s) a bar shows (inf for '?')."""
    import re

    found = re.search(r"<(\d+):(\d+)", str(bar))
    return float("inf") if found is None else 60.0 * int(found[1]) + int(found[2])


def test_progress_waits_out_the_compilation_and_ends_at_100_percent(terminal):
    import time

    from flexsat._numerics._progress import Reporter

    report = Reporter(True, "fit", total=100, compiling=True)
    bar = report._bar
    assert bar.desc == "flexsat: fit (compiling)"
    time.sleep(1.5)  # the first step, compilation included
    report("iteration 1")
    assert bar.desc == "flexsat: fit" and _left_s(bar) == float("inf")  # no estimate yet
    for k in range(2, 5):
        time.sleep(0.01)
        report(f"iteration {k}")
    # 96 steps left at ~0.01 s each: about a second, not the 2.5 min the first step implies.
    assert _left_s(bar) < 30
    report.finish("converged")  # early
    assert bar.n == bar.total == 100 and "100%" in str(bar)
    report.close()
    assert "first step (compilation included) took" in terminal()
