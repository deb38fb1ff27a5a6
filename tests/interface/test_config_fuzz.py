"""Property-based fuzzing of ``parse_config``: valid configurations, mutated, give either a valid
``Config`` or a one-line ``ValueError``, never another exception.

The starting points are the built-in default and the example tables (design, control, the
environment models, Monte Carlo, root springs); each example applies one to four mutations:
a value replaced by another of any TOML type (numbers negative, zero, huge, NaN, inf; strings,
booleans, dates, lists of any length, nested tables), a key or table deleted, an unknown or
known key or table added, a list shortened or lengthened, a number nudged (often still valid:
the valid results must write out as TOML that reads back the same). Derandomized and database-less, so
every run (and CI) draws the same examples.
"""

import copy
import datetime
import math
import tomllib

import hypothesis.strategies as st
from hypothesis import HealthCheck, event, given, settings

from flexsat._physics._control import CONTROL_TOML_EXAMPLE
from flexsat._interface._schema import _SCHEMA
from flexsat.config import DEFAULT_TOML, DESIGN_TOML_EXAMPLE, Config, parse_config


def _toml(*parts: str) -> dict:
    return tomllib.loads("\n".join(parts))


_MONTECARLO = """
[montecarlo]
samples = 8
seed = 3
chunk_size = 4
series_saves = 11
capture_threshold = 0.5
final_window = 0.25
step = "fixed"
[montecarlo.dispersions]
"booms.tip_mass" = { distribution = "truncated_normal", mean = 5.0, std = 0.5, low = 4.0 }
"attitude.rates" = { distribution = "uniform", low = -1e-3, high = 1e-3 }
"hub.inertia" = { distribution = "normal", mean = [10.0, 12.0, 8.0], std = 0.1 }
"booms.bending_stiffness" = { distribution = "lognormal", median = 5.0, sigma = 0.1 }
"""

_ENVIRONMENT = """
[aero]
reference_density = 1e-13
hub_size = [0.8, 0.6, 0.9]
corotating = true
[thermal]
sun_model = "annual"
day_of_year = 172.0
"""

_TABULATED = """
[aero]
density_table = [[700e3, 1e-13], [800e3, 1e-14], [900e3, 2e-15]]
[thermal]
sun_direction = [0.0, 1.0, 0.0]
time_constant = 30.0
"""

_SPRINGS = """
[booms]
modes = 1
root_stiffness = [1.0, 2.0]
root_damping = 0.1
log_decrement = [0.05]
[attitude]
orientation = "radial"
modal_q = [1e-3, 0.0, -1e-3, 0.0]
modal_qdot = [0.0, 1e-4, 0.0, 0.0]
[simulation]
duration = 600.0
solver = "dopri5"
"""

_CONTROL = CONTROL_TOML_EXAMPLE.replace("# max_dipole", "max_dipole").replace(
    "rate_gain = 0.0", "rate_gain = [0.1, 0.2, 0.1]"
)
_CONTROL = _CONTROL.replace("bdot_gain = 0.0", "bdot_gain = 1e4").replace(
    "wheel_momentum = 0.0", "wheel_momentum = 0.5"
)

BASES = {
    "default": _toml(DEFAULT_TOML),
    "design": _toml(DEFAULT_TOML, DESIGN_TOML_EXAMPLE),
    "control": _toml(DEFAULT_TOML, _CONTROL),
    "environment": _toml(_ENVIRONMENT),
    "tabulated": _toml(_TABULATED),
    "montecarlo": _toml(DEFAULT_TOML, _MONTECARLO),
    "springs": _toml(_SPRINGS),
}


def test_bases_are_valid():
    for name, data in BASES.items():
        assert isinstance(parse_config(copy.deepcopy(data)), Config), name


_KNOWN_KEYS = sorted({k for kinds in _SCHEMA.values() for k in kinds} | {"dispersions"})
_KNOWN_TABLES = sorted([*_SCHEMA, "montecarlo"])
_WORDS = [
    "along_track",
    "radial",
    "exprk4",
    "kvaerno5",
    "polynomial",
    "clamped_free",
    "annual",
    "inertial",
    "hub",
    "tip",
    "lbfgs",
    "adam",
    "rms_pointing",
    "length",
    "tip_mass",
    "normal",
    "uniform",
    "auto",
    "fixed",
    "booms.length",
    "",
]
_SPECIAL = [0, 0.0, -0.0, -1, -1.0, 1, 2, 3, 0.5, 100, 1e-300, -1e-300, 1e300, -1e300, 1.7e308]
_SPECIAL += [math.nan, math.inf, -math.inf, 2**31, 2**63 - 1, -(2**63), 2**63, 10**400]

keys = st.one_of(st.sampled_from(_KNOWN_KEYS + _KNOWN_TABLES), st.text(max_size=6))
scalars = st.one_of(
    st.sampled_from(_SPECIAL),
    st.floats(),
    st.integers(-(2**63), 2**63 - 1),
    st.booleans(),
    st.sampled_from(_WORDS),
    st.text(max_size=6),
    st.dates(),
    st.just(datetime.time(12, 0)),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=14), st.dictionaries(keys, inner, max_size=4)),
    max_leaves=12,
)


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _paths(node, prefix=()):
    """Every path (keys and list indices) into a nested value, parents before children."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, child in items:
        out.append((*prefix, key))
        if isinstance(child, (dict, list)):
            out.extend(_paths(child, (*prefix, key)))
    return out


def _parent(data, path):
    node = data
    for key in path[:-1]:
        node = node[key]
    return node


@st.composite
def mutated_configs(draw):
    data = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    for _ in range(draw(st.sampled_from([1, 1, 2, 3, 4]))):
        paths = _paths(data)
        op = draw(st.sampled_from(["replace", "delete", "add", "resize", "number", "tweak"] * 2))
        if op in ("number", "tweak"):  # a number leaf made special, or nudged (often valid)
            paths = [p for p in paths if _is_number(_parent(data, p)[p[-1]])] or paths
        if op == "add" or not paths:
            containers = [()] + [p for p in paths if isinstance(_parent(data, p)[p[-1]], dict)]
            where = draw(st.sampled_from(containers))
            node = _parent(data, (*where, None))
            name = draw(keys)
            node[name] = draw(values) if where else draw(st.one_of(values, st.just({})))
            continue
        path = draw(st.sampled_from(paths))
        parent, key = _parent(data, path), path[-1]
        current = parent[key]
        if op == "delete":
            del parent[key]
        elif op == "resize" and isinstance(current, list):
            n = draw(st.integers(0, 14))
            fill = current[-1] if current else 0.0
            parent[key] = (current + [copy.deepcopy(fill)] * n)[:n]
        elif op == "tweak" and _is_number(current):
            factor = draw(st.floats(0.5, 2.0))
            parent[key] = current * factor if isinstance(current, float) else current + 1
        elif op == "number" and _is_number(current):
            special = draw(st.sampled_from(_SPECIAL))
            try:
                scaled = current * special if isinstance(special, float) else special
            except OverflowError:  # a huge integer times a float
                scaled = special
            parent[key] = draw(st.sampled_from([special, scaled, -current]))
        else:
            parent[key] = draw(values)
    return data


@settings(
    max_examples=500,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(mutated_configs())
def test_parse_config_gives_a_config_or_a_one_line_value_error(data):
    try:
        cfg = parse_config(data)
    except ValueError as err:
        message = str(err)
        assert message and "\n" not in message, message
        event("ValueError")  # the outcomes' shares: pytest --hypothesis-show-statistics
        return
    event("valid")
    assert isinstance(cfg, Config)
    # A valid configuration writes out as TOML that reads back to the same configuration.
    assert parse_config(tomllib.loads(cfg.to_toml())).raw == cfg.raw
