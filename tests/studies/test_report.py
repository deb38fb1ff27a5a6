"""The Monte Carlo report's statistics: the capture probability's interval in closed form."""

import pytest


@pytest.mark.parametrize("n", [1, 4, 7, 64, 1000])
def test_capture_interval_at_the_edges(n):
    # All captured (or none): the Wilson interval is [n / (n + z^2), 1] (or [0, z^2 / (n + z^2)])
    # in closed form, and must contain p exactly (the report's error bars are p - lo, hi - p).
    from flexsat._studies._report import _wilson

    z2 = 1.959964**2
    lo, hi = _wilson(n, n)
    assert hi == 1.0 and lo == pytest.approx(n / (n + z2), rel=1e-12)
    lo, hi = _wilson(0, n)
    assert lo == 0.0 and hi == pytest.approx(z2 / (n + z2), rel=1e-12)
