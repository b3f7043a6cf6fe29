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


# --- issue 39: the reader, the suite file, the policy's answers, gym actions, Controller inputs


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_any_bytes_as_a_file_give_a_scenario_or_a_scenario_error(
    tmp_path_factory: pytest.TempPathFactory, raw: bytes
) -> None:
    path = tmp_path_factory.mktemp("bytes") / "s.toml"
    path.write_bytes(raw)
    accept_or_refuse({}, path)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 3000), st.sampled_from(["[", "{ a = ", "[[", "{b={c="]))
def test_nesting_of_any_depth_parses_or_is_refused_naming_the_depth(
    depth: int, opener: str
) -> None:
    from eeso._io import MAX_DEPTH, InputError, parse_toml

    closer = {"[": "]", "{ a = ": "}", "[[": "]]", "{b={c=": "}}"}[opener]
    text = "x = " + opener * depth + "1" + closer * depth
    try:
        data = parse_toml(text, "file f.toml")
    except InputError as err:
        msg = str(err)
        assert f"more than {MAX_DEPTH} deep" in msg or "not valid TOML" in msg
    else:
        node, seen = data["x"], 0
        while isinstance(node, dict | list):
            node = node[0] if isinstance(node, list) else next(iter(node.values()))
            seen += 1
        assert node == 1 and seen < MAX_DEPTH


suite_values = st.one_of(
    st.text(max_size=8), st.integers(), st.floats(allow_nan=True), st.booleans(),
    st.dictionaries(st.text(max_size=20), st.one_of(st.floats(), st.text(max_size=4)), max_size=3),
)  # fmt: skip


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.dictionaries(st.sampled_from(["suite", "case", "x"]),
                    st.one_of(st.dictionaries(st.sampled_from(["name", "version", "id", "zz"]),
                                              suite_values, max_size=3),
                              st.lists(st.dictionaries(st.sampled_from(
                                  ["id", "family", "description", "overrides", "scenario", "q"]),
                                  suite_values, max_size=6), max_size=3)),
                    max_size=3)
)  # fmt: skip
def test_suite_files_give_a_suite_or_a_suite_error(
    tmp_path_factory: pytest.TempPathFactory, data: dict[str, Any]
) -> None:
    import tomli_w

    from eeso.bench import Suite, SuiteError, load_suite

    path = tmp_path_factory.mktemp("suite") / "suite.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    try:
        assert isinstance(load_suite(path), Suite)
    except SuiteError as err:
        assert str(err).startswith(("suite file", "invalid scenario")), err


answers = st.one_of(
    st.none(), st.text(max_size=4), st.complex_numbers(), st.floats(),
    st.lists(st.one_of(st.floats(), st.text(max_size=3), st.complex_numbers(), st.booleans()),
             max_size=3),
    st.tuples(st.floats(), st.floats()), st.builds(object),
)  # fmt: skip


@settings(max_examples=80, deadline=None)
@given(answers)
def test_a_policy_answer_is_two_finite_torques_or_a_policy_error(answer: Any) -> None:
    from eeso.bench import PolicyError
    from eeso.bench.policy import PolicyStep

    step = PolicyStep(lambda t, pose, ref: answer, "fuzz:policy", load_scenario())
    try:
        tau = step.step(0.0, (3.0, 1.0, 0.0), (0.0,) * 6)
    except PolicyError as err:
        assert "fuzz:policy" in str(err) and "expected two finite real" in str(err)
    else:
        assert len(tau) == 2 and all(isinstance(v, float) and math.isfinite(v) for v in tau)
        assert all(isinstance(v, int | float) and not isinstance(v, bool) for v in answer)


@settings(max_examples=80, deadline=None)
@given(answers)
def test_gym_actions_are_real_pairs_or_a_value_error(action: Any) -> None:
    import numpy as np

    from eeso.gym.env import check_action

    try:
        a = check_action(action, (2,))
    except ValueError as err:
        assert "action must" in str(err)
    else:
        assert a.dtype == np.float64 and a.shape == (2,)
        assert np.asarray(action).dtype.kind in "iuf"
        assert not any(
            isinstance(v, str | bool) for v in np.ravel(np.asarray(action, dtype=object))
        )


@settings(max_examples=80, deadline=None)
@given(answers | st.tuples(st.floats(), st.floats(), st.floats()))
def test_controller_inputs_are_bounded_reals_or_a_value_error(values: Any) -> None:
    from eeso.embedded.sample import finite

    try:
        out = finite(values, 3, "measurement", "(x, y, phi)")
    except ValueError as err:
        assert str(err).startswith("measurement must be 3 finite numbers") and len(str(err)) < 400
    else:
        assert len(out) == 3 and all(abs(v) <= 1e6 for v in out)
        assert not any(isinstance(v, str | bytes | bool) for v in values)


@given(st.text(max_size=2000))
def test_messages_keep_short_words_and_cut_long_ones(text: str) -> None:
    from eeso._io import MAX_WORD, clip_message

    out = clip_message(text)
    assert max((len(w) for w in out.split()), default=0) <= max(MAX_WORD, 60 + 3 + 10 + 1)
    if all(len(w) <= MAX_WORD for w in text.split()):
        assert out == text
