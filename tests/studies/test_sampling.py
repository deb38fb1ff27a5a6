"""Monte Carlo sampling: reproducible, order-independent draws, the distributions' moments and
bounds, and the one-line errors of bad [montecarlo] tables."""

import tomllib

import numpy as np
import pytest
from helpers import MONTE_CARLO_PARAMS, MONTE_CARLO_TOML

import flexsat as fs
from flexsat.config import load_config, parse_config

N = 12
PARAMS = MONTE_CARLO_PARAMS


def _toml(samples=N, chunk=7):
    return MONTE_CARLO_TOML.format(samples=samples, chunk=chunk)


def _cfg(samples=N, chunk=7):
    return parse_config(tomllib.loads(_toml(samples, chunk)))


def test_samples_independent_of_order_and_of_other_dispersions():
    text = _toml()
    a = fs.draw_samples(text, np.arange(N))
    b = fs.draw_samples(text, [9, 2, 5])
    for path in PARAMS:
        np.testing.assert_array_equal(b[path], a[path][[9, 2, 5]])
    fewer = text.replace(
        '"booms.log_decrement" = { distribution = "lognormal", median = 0.03, sigma = 0.3 }\n', ""
    )
    assert fewer != text
    c = fs.draw_samples(fewer, np.arange(N))
    assert "booms.log_decrement" not in c
    np.testing.assert_array_equal(c["booms.tip_mass"], a["booms.tip_mass"])
    other_seed = fs.draw_samples(text.replace("seed = 7", "seed = 8"), np.arange(N))
    assert not np.array_equal(other_seed["booms.tip_mass"], a["booms.tip_mass"])


def test_distributions():
    """Moments and bounds of each distribution over 4000 draws (tolerances ~4 sigma)."""
    table = {
        "samples": 4000,
        "dispersions": {
            "booms.tip_mass": {
                "distribution": "truncated_normal",
                "mean": 5.0,
                "std": 2.0,
                "low": 4.0,
                "high": 20.0,
            },
            "booms.length": {"distribution": "uniform", "low": 14.0, "high": 16.0},
            "booms.bending_stiffness": {"distribution": "lognormal", "median": 5.0, "sigma": 0.1},
            "attitude.rates": {"distribution": "normal", "mean": [0.0, 1e-3, 0.0], "std": 1e-4},
            "orbit.true_anomaly": {
                "distribution": "truncated_normal",
                "mean": 0.0,
                "std": 1.0,
                "low": 6.0,
            },
        },
    }
    cfg = parse_config({"montecarlo": table})
    text = cfg.to_toml()
    d = fs.draw_samples(text, np.arange(4000))
    tip = d["booms.tip_mass"]
    assert tip.min() >= 4.0 and tip.max() <= 20.0
    # mean of N(5, 2) truncated to [4, 20]: 5 + 2 phi(-0.5) / (1 - Phi(-0.5)) = 6.0183
    assert abs(tip.mean() - 6.0183) < 4 * 1.3 / np.sqrt(4000)
    length = d["booms.length"]
    assert length.min() >= 14 and length.max() < 16 and abs(length.mean() - 15) < 0.04
    assert abs(np.median(np.log(d["booms.bending_stiffness"])) - np.log(5.0)) < 0.01
    assert abs(np.std(np.log(d["booms.bending_stiffness"])) - 0.1) < 0.005
    rates = d["attitude.rates"]
    assert rates.shape == (4000, 3)
    np.testing.assert_allclose(rates.mean(axis=0), [0, 1e-3, 0], atol=1e-5)
    # Far in the upper tail (truncated at 6 sigma): no cancellation, the values stay above 6.
    nu = d["orbit.true_anomaly"]
    assert nu.min() >= 6.0 and nu.mean() < 6.4


@pytest.mark.parametrize(
    "table, text",
    [
        ({"samples": 0}, "montecarlo.samples"),
        ({"sample": 10}, "montecarlo.sample: unknown key"),
        ({"series_saves": 1}, "montecarlo.series_saves"),
        (
            {"dispersions": {"booms.modes": {"distribution": "normal", "mean": 1, "std": 1}}},
            "cannot disperse 'booms.modes'",
        ),
        (
            {"dispersions": {"hub.mass": {"distribution": "gauss", "mean": 1, "std": 1}}},
            "hub.mass.distribution",
        ),
        ({"dispersions": {"hub.mass": {"distribution": "normal", "mean": 1}}}, "needs std"),
        (
            {"dispersions": {"hub.mass": {"distribution": "normal", "mean": 1, "std": -1}}},
            "std = -1.0: must be > 0",
        ),
        (
            {"dispersions": {"hub.mass": {"distribution": "uniform", "low": 2, "high": 1}}},
            "low must be <= high",
        ),
        (
            {
                "dispersions": {
                    "hub.mass": {"distribution": "truncated_normal", "mean": 1, "std": 1}
                }
            },
            "low and/or high",
        ),
    ],
)
def test_bad_montecarlo_tables(table, text):
    with pytest.raises(ValueError, match=None) as err:
        parse_config({"montecarlo": table})
    assert text in str(err.value)


def test_config_round_trip_and_unquoted_paths():
    cfg = _cfg()
    again = parse_config(tomllib.loads(cfg.to_toml()))
    assert again.montecarlo == cfg.montecarlo and again.raw == cfg.raw
    unquoted = parse_config(
        tomllib.loads(
            "[montecarlo.dispersions]\n"
            'booms.tip_mass = { distribution = "uniform", low = 4.0, high = 6.0 }\n'
        )
    )
    assert [d.path for d in unquoted.montecarlo.dispersions] == ["booms.tip_mass"]
    assert load_config(None).montecarlo is None
