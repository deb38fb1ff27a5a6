"""The satellites the reference model is run on, and the convergence bookkeeping in K.

Every case is a plain dict shaped like flexsat's TOML tables ([hub], [booms], [orbit]) plus
the orientation; ``DEFAULT`` mirrors ``flexsat config --default`` (the tests check that it still
does) with the booms undamped. The cached JSON stores each case's dict, so a test can tell a
cache produced from other parameters.
"""

from __future__ import annotations

import copy

import numpy as np

DEFAULT = {
    "hub": {"mass": 100.0, "inertia": [10.0, 12.0, 8.0]},
    "booms": {
        "length": 15.0,
        "mass": 0.3,
        "tip_mass": 5.0,
        "bending_stiffness": 5.0,
        "mount_angle": 0.0,
        "root_offset": [0.0, 0.5],
        "log_decrement": 0.0,
    },
    "orbit": {"mu": 3.986004418e14, "semi_major_axis": 7178137.0, "eccentricity": 0.0},
}


def variant(orientation="along_track", **booms):
    sat = copy.deepcopy(DEFAULT)
    sat["booms"].update(booms)
    return {"satellite": sat, "orientation": orientation}


def weak_gravity(case, factor):
    """The case with the gravitational parameter scaled by `factor` (the same orbit radius)."""
    case = copy.deepcopy(case)
    case["satellite"]["orbit"]["mu"] *= factor
    return case


# Natural-frequency cases (circular orbit, relative equilibrium).
MODE_CASES = {
    "default": variant(),
    "root_spring_soft": variant(root_stiffness=1.0),  # 3 EJ / L
    "root_spring_stiff": variant(root_stiffness=100.0),  # 300 EJ / L
    "radial": variant("radial"),
    "swept": variant(mount_angle=0.3),
    # Swept booms bow under the gravity-gradient and centrifugal load (tip 1.1e-3 L on the
    # default booms); the two below separate the geometry of the sweep from the bow: ten times
    # stiffer booms (a tenth of the bow) and a 1e4 times weaker field (no bow to speak of).
    "swept_stiff": variant(mount_angle=0.3, bending_stiffness=50.0),
    "swept_weak_gravity": weak_gravity(variant(mount_angle=0.3), 1e-4),
}

# Static bow of soft swept booms: EJ lowered so that the gravity-gradient and centrifugal load
# bows the tips by about 1%, 3% and 6% of L.
STATIC_CASES = {
    "swept_bow_1pct": variant(mount_angle=0.3, bending_stiffness=0.5),
    "swept_bow_3pct": variant(mount_angle=0.3, bending_stiffness=0.16),
    "swept_bow_6pct": variant(mount_angle=0.3, bending_stiffness=0.075),
}

# 2-orbit trajectories from pitch 0.1, yaw 0.02, roll 0.05 rad (flexsat's default start), booms
# straight at rest, body rates zero relative to the orbital frame; the chain reduced to the lowest
# TRAJECTORY_MODES cantilever modes per boom and plane (reduced.py), flexsat at n = that.
ANGLES = (0.1, 0.02, 0.05)
TRAJECTORY_MODES = 1
TRAJECTORY_CASES = {
    "circular": variant(),
    "elliptic": {
        "satellite": {
            **copy.deepcopy(DEFAULT),
            "orbit": {**DEFAULT["orbit"], "eccentricity": 0.05},
        },
        "orientation": "along_track",
    },
}


def richardson(ks, values, order=2.0):
    """Extrapolate values(K) (leading axis K, K doubling) to K -> infinity.

    Returns the extrapolation from the two finest K at the nominal `order`; the observed order
    log2((f1 - f2) / (f2 - f3)) of the three finest; and an error estimate, the change of the
    extrapolation between the two finest pairs, |R(K2, K3) - R(K1, K2)|. That bounds the error
    of R(K2, K3) when the next term of the error is of order 3 or higher in 1/K (it is then at
    most 1/7 of the change).
    """
    v = np.asarray(values, dtype=float)
    r = 2.0**order
    ext = v[-1] + (v[-1] - v[-2]) / (r - 1)
    if len(ks) < 3:
        return ext, np.full_like(ext, np.nan), np.abs(v[-1] - v[-2])
    d1, d2 = v[-2] - v[-3], v[-1] - v[-2]
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log2(np.abs(d1 / d2))
    ext_prev = v[-2] + d1 / (r - 1)
    return ext, p, np.abs(ext - ext_prev)


# Grid Convergence Index safety factor (Roache) for an error estimated from an observed order.
SAFETY = 1.25


def trajectory_convergence(ks, angles, rigid):
    """The convergence in K of whole runs, each angle apart, in the max norm over the run.

    angles (K, T, 3) at K = ks (doubling, at least four), rigid (T, 3) the rigid satellite's run.
    The reference is R(K3, K4), the order-2 extrapolation of the two finest runs. Its error is
    estimated from the extrapolations' own convergence: R(K1, K2), R(K2, K3), R(K3, K4) change by
    D1 then D2 (max over the run), whose observed order q = log2(D1 / D2) gives the error of the
    last, SAFETY * D2 / (2^q - 1), with no order assumed (infinite where D does not fall).

    Returns a dict: "extrapolated_angles_rad" (T, 3); "observed_order" of the runs themselves,
    log2 of the ratio of successive changes, one row per three consecutive K (3 angles each);
    "extrapolation_order" q (3,); "error_estimate_rad" (3,); "imprint_rad" (3,), each angle's
    own largest difference between the flexible and the rigid satellite.
    """
    if len(ks) < 4:
        raise ValueError(f"K = {list(ks)}: the trajectories' error estimate needs four K")
    a = np.asarray(angles, dtype=float)
    change = np.abs(np.diff(a, axis=0)).max(axis=1)  # (K - 1, 3)
    orders = np.log2(change[:-1] / change[1:])
    ext = a[1:] + (a[1:] - a[:-1]) / 3.0  # R(K_j, K_j+1), (K - 1, T, 3)
    d = np.abs(np.diff(ext, axis=0)).max(axis=1)  # (K - 2, 3)
    q = np.log2(d[-2] / d[-1])
    with np.errstate(divide="ignore"):
        err = np.where(q > 0, SAFETY * d[-1] / (2.0**q - 1.0), np.inf)
    return {
        "extrapolated_angles_rad": ext[-1].tolist(),
        "observed_order": orders.tolist(),
        "extrapolation_order": q.tolist(),
        "error_estimate_rad": err.tolist(),
        "imprint_rad": np.abs(ext[-1] - np.asarray(rigid)).max(axis=0).tolist(),
    }
