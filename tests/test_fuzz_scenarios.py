"""Fuzz (hypothesis) of the scenario table: pinned values, randomize ranges and held-out files.

Every bad value (wrong type, non-finite, wrong sign, outside its physical range or the env's limits)
is refused with a ValueError whose message names the parameter and the value; every value inside
the allowed region is accepted and lands in the scenario exactly. Envs are made once per robot
(randomize=True, so pinned values are checked against the worst case of the other draws).
"""

from __future__ import annotations

import functools
import json
import math

import gymnasium as gym
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tt_envs
from tt_envs import scenarios
from tt_envs.scenarios import BOUNDS, PARAMETERS, ScenarioError, ScenarioLimits, load_heldout

ENV_IDS = sorted(tt_envs.ENV_IDS)
FAST = settings(max_examples=80)


@functools.cache
def env(env_id: str):
    return gym.make(env_id, randomize=True, episode_length=0.04, inner_loop="python").unwrapped


def upper(env_id: str, name: str, consistency: bool = True) -> tuple[float, bool]:
    """The tightest upper bound of parameter ``name`` in this env and whether it is open (with
    ``consistency``: also against the other parameters' randomisation ranges, as for a pinned value)."""
    e = env(env_id)
    lim = ScenarioLimits.of_env(e)
    b = BOUNDS[name]
    hi, open_ = b.hi, b.hi_open
    if name in ("desired_force", "sensor_noise", "disturbance_amplitude", "sensor_bias"):
        hi, open_ = min(hi, lim.force_limit), True
    if name == "disturbance_frequency":
        hi, open_ = min(hi, 0.5 / lim.physics_dt), True
    if name == "trajectory_amplitude":
        hi = min(hi, lim.max_amplitude)
    if name == "stiffness" and consistency:  # the start penetration k * depth must stay below the force limit
        depth = -e.randomization["surface_offset"][0]
        hi, open_ = min(hi, lim.force_limit / depth), True
    return hi, open_


def lower(env_id: str, name: str, consistency: bool = True) -> tuple[float, bool]:
    e = env(env_id)
    b = BOUNDS[name]
    if name == "surface_offset" and consistency:  # the start penetration k * depth must stay below the force limit
        k_hi = e.randomization["stiffness"][1]
        return max(b.lo, -e.force_limit / k_hi), True
    if name == "sensor_bias":
        return -e.force_limit, True
    if name == "trajectory_period":
        return 2 * e.dt_physics, True
    return b.lo, b.lo_open


NOT_NUMBERS = st.one_of(st.text(max_size=8), st.booleans(), st.none(), st.lists(st.floats(), max_size=2),
                        st.dictionaries(st.text(max_size=2), st.integers(), max_size=1), st.just(1j))
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])


def bad_number(env_id: str, name: str, consistency: bool = True) -> st.SearchStrategy[float]:
    """Finite numbers outside the allowed interval (below the lower or above the upper bound)."""
    lo, lo_open = lower(env_id, name, consistency)
    hi, hi_open = upper(env_id, name, consistency)
    out = []
    if math.isfinite(lo):
        out.append(st.floats(max_value=lo, exclude_max=not lo_open, allow_nan=False, allow_infinity=False,
                             min_value=lo - 1e9))
    if math.isfinite(hi):
        out.append(st.floats(min_value=hi, exclude_min=not hi_open, allow_nan=False, allow_infinity=False,
                             max_value=hi + 1e9))
    return st.one_of(*out) if out else st.nothing()


def good_number(env_id: str, name: str) -> st.SearchStrategy[float]:
    lo, lo_open = lower(env_id, name)
    hi, hi_open = upper(env_id, name)
    hi = min(hi, 1e6)
    lo = max(lo, -1e6)
    return st.floats(min_value=lo, max_value=hi, exclude_min=lo_open, exclude_max=hi_open, allow_nan=False)


@st.composite
def bad_pin(draw):
    env_id = draw(st.sampled_from(ENV_IDS))
    name = draw(st.sampled_from(list(PARAMETERS)))
    kind = draw(st.sampled_from(["type", "nonfinite", "range"]))
    if kind == "type":
        value = draw(NOT_NUMBERS)
    elif kind == "nonfinite":
        value = draw(NON_FINITE)
    else:
        value = draw(bad_number(env_id, name))
    return env_id, name, value


@FAST
@given(bad_pin())
def test_a_bad_pinned_value_is_refused_naming_it(case):
    env_id, name, value = case
    with pytest.raises(ValueError) as err:
        env(env_id).reset(seed=0, options={"scenario": {name: value}})
    msg = str(err.value)
    assert name in msg, msg
    penetration = name in ("surface_offset", "stiffness") and "deep in the surface" in msg
    if penetration:  # the start-penetration check names both values with %g
        assert f"{value:g}" in msg and "force_limit" in msg, msg
    else:
        assert repr(value)[:40] in msg, msg


@FAST
@given(st.data())
def test_every_allowed_pinned_value_is_accepted_exactly(data):
    env_id = data.draw(st.sampled_from(ENV_IDS))
    name = data.draw(st.sampled_from(list(PARAMETERS)))
    value = data.draw(good_number(env_id, name))
    _, info = env(env_id).reset(seed=1, options={"scenario": {name: value}})
    assert info["scenario"][name] == value


@FAST
@given(st.data())
def test_bad_randomize_ranges_are_refused_naming_the_parameter(data):
    env_id = data.draw(st.sampled_from(ENV_IDS))
    name = data.draw(st.sampled_from(list(PARAMETERS)))
    # A range alone (the others at their nominal values): no start penetration unless the offset is < 0.
    bad = data.draw(st.one_of(NOT_NUMBERS, NON_FINITE, bad_number(env_id, name, consistency=False)))
    shape = data.draw(st.sampled_from(["lo", "hi", "single"]))
    good = data.draw(good_number(env_id, name))
    rng = {"lo": [bad, good], "hi": [good, bad], "single": bad}[shape]
    if shape == "single" and isinstance(bad, list) and len(bad) == 2 and all(math.isfinite(v) for v in bad):
        rng = [bad[0], "x"]   # a 2-list of finite floats could be a valid range: make it bad
    with pytest.raises(ValueError) as err:
        gym.make(env_id, randomize={name: rng}, episode_length=0.04)
    assert name in str(err.value), str(err.value)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_consistency_with_the_force_limit_names_both_values(env_id):
    e = env(env_id)
    fl = e.force_limit
    for options in ({"desired_force": fl}, {"desired_force": 2 * fl}):
        with pytest.raises(ValueError, match=rf"desired_force=.* force_limit={fl:g}"):
            e.reset(options={"scenario": options})
    with pytest.raises(ValueError, match=rf"desired_force.*force_limit={fl:g}"):
        gym.make(env_id, randomize={"desired_force": [1.0, 2 * fl]})
    k = 1e5
    with pytest.raises(ValueError, match=r"surface_offset=.*stiffness=.*force_limit"):
        e.reset(options={"scenario": {"stiffness": k, "surface_offset": -2 * fl / k}})
    with pytest.raises(ValueError, match=r"Nyquist"):
        e.reset(options={"scenario": {"disturbance_frequency": 0.5 / e.dt_physics}})
    with pytest.raises(ValueError, match=rf"trajectory_amplitude=.*<= {e.max_amplitude:g} m"):
        e.reset(options={"scenario": {"trajectory_amplitude": e.max_amplitude * 1.01}})
    with pytest.raises(ValueError, match="force_limit"):   # the default ranges checked against the limit
        gym.make(env_id, randomize=True, force_limit=1.2 * float(e.nominal_scenario["desired_force"]))


def test_scenario_limits_without_an_env_check_the_table_only():
    assert scenarios.check_scenario({"desired_force": 1e6, "disturbance_frequency": 1e4}) == \
        {"desired_force": 1e6, "disturbance_frequency": 1e4}
    assert scenarios.check_scenario(None) == {}
    with pytest.raises(ScenarioError, match="friction=1.6"):
        scenarios.check_value("friction", 1.6)
    with pytest.raises(ScenarioError, match="a scenario must be a mapping"):
        scenarios.check_scenario([("friction", 0.1)])


HELDOUT_KEYS = st.sampled_from(list(PARAMETERS))


def yaml_value(v) -> str:
    """``v`` as YAML that reads back as exactly ``v`` (strings always quoted: an unquoted ``1e5`` is a number)."""
    if isinstance(v, float) and not math.isfinite(v):
        return ".nan" if math.isnan(v) else (".inf" if v > 0 else "-.inf")
    if isinstance(v, (bool, str, list, dict)):
        return json.dumps(v, allow_nan=False) if not isinstance(v, list) else \
            "[" + ", ".join(yaml_value(x) for x in v) + "]"
    return repr(v)


@settings(max_examples=25)
@given(name=HELDOUT_KEYS, value=st.one_of(NOT_NUMBERS.filter(lambda v: v is not None and v != 1j), NON_FINITE,
                                          st.floats(min_value=1e7, max_value=1e9)),
       row=st.integers(0, 2))
def test_a_bad_heldout_value_is_refused_with_file_line_key_and_value(tmp_path_factory, name, value, row):
    path = tmp_path_factory.mktemp("h") / "h.yaml"
    rows = [{"name": f"s{i}", "friction": 0.1} for i in range(3)]
    rows[row][name] = value
    text = "heldout: t\nenv_id: TargetTrack-PUMA-v0\nenv_kwargs: {episode_length: 0.1}\nscenarios:\n"
    text += "".join("  - {" + ", ".join(f"{k}: {yaml_value(v)}" for k, v in r.items()) + "}\n" for r in rows)
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_heldout(path)
    msg = str(err.value)
    assert f"{path}:{5 + row}:" in msg and name in msg and f"'s{row}'" in msg, msg


def test_heldout_consistency_with_the_env_is_checked_at_load(tmp_path):
    path = tmp_path / "h.yaml"
    path.write_text("heldout: t\nenv_id: TargetTrack-PUMA-v0\nenv_kwargs: {force_limit: 20.0}\nscenarios:\n"
                    "  - {name: a, desired_force: 10.0}\n  - {name: b, desired_force: 25.0}\n")
    with pytest.raises(ScenarioError, match=rf"{path}:6: scenario 'b'.*desired_force=25.0.*force_limit=20"):
        load_heldout(path)
    path.write_text("heldout: t\nenv_id: TargetTrack-Nope-v0\nscenarios: [{name: a}]\n")
    with pytest.raises(ScenarioError, match=rf"{path}:2: env_id='TargetTrack-Nope-v0' is not allowed"):
        load_heldout(path)
    path.write_text("heldout: t\nenv_id: TargetTrack-PUMA-v0\nenv_kwargs: {wall_colour: red}\nscenarios: [{name: a}]\n")
    with pytest.raises(ScenarioError, match=rf"{path}:3: env_kwargs rejected.*wall_colour"):
        load_heldout(path)
    path.write_text("heldout: t\nenv_id: TargetTrack-PUMA-v0\nscenarios:\n  - {name: a, stiffness: 1e-4}\n")
    assert load_heldout(path).scenarios[0]["stiffness"] == 1e-4   # 1e-4 without a dot is a number here


@pytest.mark.parametrize("robot", sorted(scenarios.ROBOT_ENV_IDS))
def test_every_shipped_heldout_set_loads(robot):
    h = load_heldout(robot)
    assert len(h.scenarios) == 20 and all(h.where(s["name"]).startswith(str(h.path)) for s in h.scenarios)
