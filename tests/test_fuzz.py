"""Fuzz the scenario schema and ``--set`` (issue 14): whatever a user writes, the answer is a
validated scenario or a :class:`ScenarioError` (exit 2 in the CLI), never a traceback."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eeso.cli import cli
from eeso.scenario import Scenario, ScenarioError, load_scenario, parse_value


def _leaves(node: Any, prefix: str = "") -> list[str]:
    if isinstance(node, dict):
        return [k for key, v in node.items() for k in _leaves(v, f"{prefix}{key}.")]
    if isinstance(node, list) and node and isinstance(node[0], dict):
        return [k for i, v in enumerate(node) for k in _leaves(v, f"{prefix}{i}.")]
    return [prefix[:-1]]


KEYS = sorted(
    set(_leaves(Scenario().model_dump(exclude_none=True)))
    | {
        "controller.sample_period", "controller.model.l", "actuator.torque_limit",
        "actuator.torque_rate_limit", "actuator.wheel_speed_limit", "observer.bandwidth",
        "observer.beta1", "disturbance.v.amplitude", "disturbance.w.3.omega", "disturbance.v",
        "reference.type", "reference.points", "reference.path", "plant.friction", "robot.zz",
        "sensor", "nosuch.key",
    }
)  # fmt: skip
# keys that keep an ``eeso run`` short (the step count and plant stay as in the base file)
RUN_KEYS = [
    k for k in KEYS if not k.startswith(("simulation", "plant", "controller.sample_period"))
]

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e-320, 1e308, -1e308, 1e6, 1e6 + 1, 2.0**53]),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.sampled_from([2**53, 2**53 + 1, 2**63, 2**64, 10**400, -1]),
)
values = st.recursive(
    st.one_of(numbers, st.booleans(), st.text(max_size=8), st.none()),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)
set_texts = st.one_of(
    numbers.map(lambda v: repr(v) if not isinstance(v, float) or math.isfinite(v) else str(v)),
    st.sampled_from(["nan", "inf", "-inf", "[1, 2, 3]", "[[1, 0], [0, 1]]", '"eeso"', "{a = 1}",
                     "abc", "", "1e308", "1e309", "true", "[nan]", "'x'", "[", "0x10", "1_000"]),
    st.text(max_size=12),
)  # fmt: skip
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def accept_or_refuse(overrides: dict[str, Any], path: Path | None = None) -> None:
    try:
        sc = load_scenario(path, overrides)
    except ScenarioError as err:
        assert str(err).strip()
        return
    assert isinstance(sc, Scenario)


@FAST
@given(st.dictionaries(st.sampled_from(KEYS), values, min_size=1, max_size=3))
def test_overrides_give_a_scenario_or_a_scenario_error(overrides: dict[str, Any]) -> None:
    accept_or_refuse(overrides)


@FAST
@given(st.sampled_from(KEYS), set_texts)
def test_set_values_give_a_scenario_or_a_scenario_error(key: str, text: str) -> None:
    accept_or_refuse({key: parse_value(text)})


@FAST
@given(st.text(alphabet="ab.0123 _", max_size=12), values)
def test_arbitrary_dotted_keys_give_a_scenario_or_a_scenario_error(key: str, value: Any) -> None:
    accept_or_refuse({key: value})


@settings(max_examples=60, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["robot", "initial", "reference", "disturbance", "observer", "controller",
                         "sensor", "actuator", "simulation", "plant", "other"]),
        st.dictionaries(st.sampled_from(["l", "x", "type", "v", "duration", "seed", "bandwidth",
                                         "radius", "kp", "noise_std", "path", "zz"]),
                        st.one_of(numbers, st.text(max_size=5), st.lists(numbers, max_size=3)),
                        max_size=3),
        max_size=3,
    )
)  # fmt: skip
def test_scenario_files_give_a_scenario_or_a_scenario_error(
    tmp_path_factory: pytest.TempPathFactory, data: dict[str, Any]
) -> None:
    import tomli_w

    path = tmp_path_factory.mktemp("fuzz") / "s.toml"
    clean = {s: {k: v for k, v in sec.items() if not _too_big(v)} for s, sec in data.items()}
    path.write_bytes(tomli_w.dumps(clean).encode())
    accept_or_refuse({}, path)


def _too_big(v: Any) -> bool:
    """tomli_w cannot write integers beyond 64 bits (they are tested through overrides)."""
    vals = v if isinstance(v, list) else [v]
    return any(isinstance(x, int) and not -(2**63) <= x < 2**63 for x in vals)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("tiny") / "tiny.toml"
    path.write_text("[simulation]\nduration = 0.02\ndt = 1e-3\nsteady_state_from = 0.0\n")
    return path


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(RUN_KEYS), set_texts)
def test_cli_run_exits_0_2_or_3_never_a_traceback(tiny: Path, key: str, text: str) -> None:
    res = CliRunner().invoke(cli, ["run", str(tiny), "--set", f"{key}={text}", "--json"])
    assert res.exit_code in (0, 2, 3), (key, text, res.output, res.exception)
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert "Traceback" not in res.output
