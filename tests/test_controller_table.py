"""A new control law is its kernel, its class and one controller-table row per robot (docs/design.md,
*Where a change goes*): this module makes exactly those edits for a toy PD law, here and nowhere else,
and runs it on every robot in every action mode through ``gym.make``, the compiled step against the
Python reference loop."""

from __future__ import annotations

import re
from importlib import import_module
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from numba import njit

import tt_envs  # noqa: F401
from tt_envs.control.laws import Law
from tt_envs.control.table import ControllerSpec
from tt_envs.envs.options import ACTION_MODES
from tt_envs.registry import ROBOTS

DESIGN = Path(__file__).resolve().parents[1] / "docs" / "design.md"


# Edit 1: the kernel. Module-level (not a closure), so that a generated step module can import it by
# its module and name.
@njit(cache=True)
def toy_pd_law(s, J, X_e, V_e, F_e, F_d, g, dt, delta, out) -> None:
    """``tau = g + J^T [S (kp X_e + kd V_e) + (I-S) (F_d + kf F_e)]``: a task-space PD on the position
    axes, the desired force plus a proportional term on the force axes; no integrator."""
    kp, kd, kf = s.gains[0], s.gains[1], s.gains[2]
    n, nu = J.shape
    for j in range(nu):
        acc = g[j]
        for i in range(n):
            acc += J[i, j] * (delta[i] * (kp * X_e[i] + kd * V_e[i]) + (1.0 - delta[i]) * (F_d[i] + kf * F_e[i]))
        out[j] = acc


# Edit 2: the class.
class ToyPD(Law):
    gain_names = ("kp", "kd", "kf")
    name = "toy_pd"
    kernel = toy_pd_law


# Edit 3: one row per robot. The damping is bounded by the lightest joint at the 1 ms step (planar wrist).
TOY_ROWS: dict[str, ControllerSpec] = {
    "planar": ControllerSpec(ToyPD, (0.0, 1.0, 1.0), {"kp": 500.0, "kd": 20.0, "kf": 1.0}, ("kp", "kd", "kf")),
    "puma": ControllerSpec(ToyPD, (0.0, 1.0, 1.0, 1.0, 1.0, 1.0), {"kp": 2000.0, "kd": 50.0, "kf": 1.0},
                           ("kp", "kd", "kf")),
    "stewart": ControllerSpec(ToyPD, (1.0, 1.0, 0.0, 1.0, 1.0, 1.0), {"kp": 200.0, "kd": 20.0, "kf": 1.0},
                              ("kp", "kd", "kf"), jacobian="J"),
}


def _table(robot) -> dict[str, ControllerSpec]:
    return import_module(robot.entry_point.split(":")[0]).CONTROLLERS


@pytest.fixture
def toy_law(monkeypatch):
    assert set(TOY_ROWS) == {r.name for r in ROBOTS}, "every robot gets a toy row"
    for robot in ROBOTS:
        monkeypatch.setitem(_table(robot), "toy_pd", TOY_ROWS[robot.name])


def _episode(env, mode: str, seed: int = 3):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    scale = 0.02 if mode == "torque" else 0.3
    rewards, observations, infos = [], [obs], [info]
    while True:
        obs, r, term, trunc, info = env.step(rng.uniform(-scale, scale, env.action_space.shape))
        rewards.append(r)
        observations.append(obs)
        infos.append(info)
        if term or trunc:
            return np.array(rewards), np.array(observations), infos, term


def _assert_close(ref, got, what: str) -> None:
    """Equal within 1e-9 of the reference's magnitude (at least 1), as tests/test_compiled_loop.py."""
    ref, got = np.asarray(ref, dtype=float), np.asarray(got, dtype=float)
    scale = max(1.0, float(np.abs(ref).max(initial=0.0)))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * scale, err_msg=what)


@pytest.mark.parametrize("robot", ROBOTS, ids=[r.name for r in ROBOTS])
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_toy_law_runs_in_every_mode_and_the_compiled_step_is_the_reference(toy_law, robot, mode):
    runs = {}
    for loop in ("python", "compiled"):
        env = gym.make(robot.env_id, controller="toy_pd", action_mode=mode, inner_loop=loop, randomize=True,
                       episode_length=0.3, agent_dt=0.02).unwrapped
        assert type(env.law) is ToyPD and env.controller == "toy_pd"
        np.testing.assert_array_equal(env.delta, TOY_ROWS[robot.name].selection)
        assert env.nominal_gains == TOY_ROWS[robot.name].nominal_gains
        n = env.n_task
        assert env.action_space.shape == {"gains": (3,), "impedance": (n,), "impedance_variable": (2 * n,)}.get(
            mode, (env.model.nu,))
        rewards, observations, infos, terminated = _episode(env, mode)
        assert rewards.size == 15 and np.isfinite(rewards).all()
        assert not terminated   # the toy law holds every robot through the episode
        m = infos[-1]["episode_metrics"]
        assert rewards.sum() == pytest.approx(-m["cost"], rel=1e-12)
        runs[loop] = (env.episode_log(), rewards, observations)
    (log_py, r_py, obs_py), (log_c, r_c, obs_c) = runs["python"], runs["compiled"]
    assert set(log_py) == set(log_c)
    for key in log_py:
        _assert_close(log_py[key], log_c[key], key)
    _assert_close(r_py, r_c, "rewards")
    _assert_close(obs_py, obs_c, "observations")


def test_the_toy_kernel_is_importable_by_module_and_name():
    assert getattr(import_module(toy_pd_law.__module__), toy_pd_law.__name__) is toy_pd_law


@pytest.mark.parametrize("robot", ROBOTS, ids=[r.name for r in ROBOTS])
def test_the_keyword_check_reads_the_table(monkeypatch, robot):
    cls = robot.env_class()
    assert cls.controllers is _table(robot)   # the class and the module share one table
    with pytest.raises(ValueError, match=r"controller='toy_pd' is not allowed; choose one of \[.*'hybrid'"):
        gym.make(robot.env_id, controller="toy_pd")
    monkeypatch.setitem(_table(robot), "toy_pd", TOY_ROWS[robot.name])
    with pytest.raises(ValueError, match=r"controller='pid' is not allowed; choose one of \[.*'toy_pd'\]"):
        gym.make(robot.env_id, controller="pid")
    with pytest.raises(ValueError, match=r"gains: unknown gain\(s\) \['c1'\]; allowed: \['kd', 'kf', 'kp'\]"):
        gym.make(robot.env_id, controller="toy_pd", gains={"c1": 1.0})
    assert gym.make(robot.env_id, controller="toy_pd", gains={"kf": 2.0}).unwrapped.law.gains["kf"] == 2.0


def test_a_row_asking_for_a_matrix_the_robot_does_not_compute_is_refused(monkeypatch):
    planar = next(r for r in ROBOTS if r.name == "planar")
    row = ControllerSpec(ToyPD, (0.0, 1.0, 1.0), TOY_ROWS["planar"].nominal_gains, ("kp",), jacobian="J_inv")
    monkeypatch.setitem(_table(planar), "toy_pd", row)
    with pytest.raises(ValueError, match=r"controller='toy_pd': its law takes J_inv, which PlanarWallEnv does not"):
        gym.make(planar.env_id, controller="toy_pd")


@pytest.mark.parametrize("kwargs, match", [
    ({"nominal_gains": {"kp": 1.0, "kd": 1.0}}, r"must name exactly the gains of ToyPD: \['kp', 'kd', 'kf'\]"),
    ({"action_gains": ("kp", "c1")}, r"action gains \['c1'\] are not gains of ToyPD"),
    ({"selection": (0.0, 0.5, 1.0)}, r"selection mask entries must be 0 \(force\) or 1"),
    ({"jacobian": "J^T"}, r"jacobian='J\^T'; choose one of \['J', 'J_inv'\]"),
])
def test_a_bad_row_is_refused_when_written(kwargs, match):
    row = {"law": ToyPD, "selection": (0.0, 1.0, 1.0), "nominal_gains": {"kp": 1.0, "kd": 1.0, "kf": 1.0},
           "action_gains": ("kp",), **kwargs}
    with pytest.raises(ValueError, match=match):
        ControllerSpec(**row)


def test_design_md_lists_the_edits_this_module_makes():
    """The claim in design.md is this module: three edits, the ones above, and this file as the proof."""
    text = DESIGN.read_text(encoding="utf-8")
    bullet = text[text.index("- **A new control law**"):text.index("- **A new shared keyword**")]
    assert "three edits" in bullet and "tests/test_controller_table.py" in bullet
    steps = re.findall(r"^  (\d)\. ", bullet, flags=re.M)
    assert steps == ["1", "2", "3"]
    assert "kernel" in bullet and "`Law` subclass" in bullet and "`CONTROLLERS` table" in bullet
