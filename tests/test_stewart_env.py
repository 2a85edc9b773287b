"""TargetTrack-Stewart-v0: API checkers, keywords, nominal gains, and the paper's 12 s experiment.

The two full episodes (TT with the paper's gains, HC with ours) run once per module and feed the
experiment tests: loop closure under the contact load, J^-1 against the simulated leg rates,
steady-state force and x tracking, and the paper's ordering (HC beats TT, Table 8).
"""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import tt_envs  # noqa: F401
from baselines.bench import controller_cost
from tt_envs.robots.stewart.env import StewartPlaneEnv


@pytest.mark.parametrize("controller", list(StewartPlaneEnv.controllers))
def test_gymnasium_and_sb3_checkers_pass(controller):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("TargetTrack-Stewart-v0", controller=controller, episode_length=0.2)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(StewartPlaneEnv(controller=controller, episode_length=0.2, pose_source="fk"), warn=True)
    env.close()


def test_nominal_gains():
    # The paper's c_F = -0.05 is written with the reaction force: ours is +0.05.
    table = StewartPlaneEnv.controllers
    assert table["target_tracking"].nominal_gains == {"kp": 100.0, "ki": 1.0, "kd": 10.0, "c_f": 0.05}
    # HC keeps TT's position loop; its force loop matches TT's at home: c1 = c2 = 0.05 * sum_i w_iz^2.
    assert table["hybrid"].nominal_gains == {"kp": 100.0, "ki": 1.0, "kd": 10.0, "c1": 0.235, "c2": 0.235}
    assert table["position"].nominal_gains == table["hybrid"].nominal_gains


def test_action_zero_is_nominal_and_action_layout_per_controller():
    env = StewartPlaneEnv(controller="target_tracking", episode_length=0.1)
    env.reset(seed=0)
    env.step(np.zeros(4))
    assert env.law.gains == StewartPlaneEnv.controllers["target_tracking"].nominal_gains
    env.step(np.array([1.0, 0.0, -1.0, 0.5]))
    assert env.law.gains["kp"] == pytest.approx(1000.0) and env.law.gains["kd"] == pytest.approx(1.0)
    for c in StewartPlaneEnv.controllers:
        shape = StewartPlaneEnv(controller=c, episode_length=0.1).action_space.shape
        assert shape == (len(StewartPlaneEnv.controllers[c].action_gains),)


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"controller": "force"}, ValueError, "controller='force' is not offered.*frictionless.*target_tracking"),
    ({"controller": "pid"}, ValueError, "controller='pid'.*target_tracking"),
    ({"pose_source": "camera"}, ValueError, "pose_source='camera'.*simulator.*fk"),
    ({"plane_stifness": 100.0}, TypeError, "plane_stifness.*allowed keywords.*plane_stiffness"),
    ({"gains": {"c1": 1.0}}, ValueError, "c1"),
    ({"gains": {"kp": -1.0}}, ValueError, "kp=-1.0"),
    ({"plane_damping": -1.0}, ValueError, "plane_damping=-1.0"),
    ({"fk_tolerance": 0.0}, ValueError, "fk_tolerance=0.0"),
    ({"fk_max_iterations": 0}, ValueError, "fk_max_iterations=0"),
    ({"gravity": "yes"}, ValueError, "gravity='yes'"),
    ({"trajectory_amplitude": 0.5}, ValueError, "trajectory_amplitude=0.5"),
    ({"physics_dt": 0.005}, ValueError, "physics_dt=0.005"),
    ({"agent_dt": 0.0015}, ValueError, "agent_dt=0.0015"),
])
def test_bad_keywords_raise_naming_the_value(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        gym.make("TargetTrack-Stewart-v0", **kwargs)


def test_pickles_with_its_keywords():
    env = StewartPlaneEnv(controller="hybrid", pose_source="fk", plane_damping=2.0, episode_length=0.1)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.controller == "hybrid" and clone.pose_source == "fk" and clone.contact.damping == 2.0


def _run(env, actions, seed=123):
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("pose_source", ["simulator", "fk"])
def test_two_runs_with_one_seed_are_identical(pose_source):
    actions = np.random.default_rng(7).uniform(-0.5, 0.5, size=(25, 4))
    o1, r1 = _run(StewartPlaneEnv(pose_source=pose_source, episode_length=0.5), actions)
    o2, r2 = _run(StewartPlaneEnv(pose_source=pose_source, episode_length=0.5), actions)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)


def test_return_equals_minus_weighted_error_integral():
    env = StewartPlaneEnv(controller="hybrid", episode_length=0.53, position_scale=0.02, force_scale=4.0)
    env.reset(seed=0)
    ret = 0.0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(5))
        ret += r
        if term or trunc:
            break
    m = info["episode_metrics"]
    assert m["n_samples"] == 530
    assert ret == pytest.approx(-(m["position_integral"] / 0.02 + m["force_integral"] / 4.0), rel=1e-12)


def test_fk_pose_source_reports_iterations_and_matches_the_simulator_pose():
    env_fk = StewartPlaneEnv(controller="target_tracking", pose_source="fk", episode_length=1.0)
    env_sim = StewartPlaneEnv(controller="target_tracking", pose_source="simulator", episode_length=1.0)
    env_fk.reset(seed=0)
    env_sim.reset(seed=0)
    while True:
        _, _, _, _, i_sim = env_sim.step(np.zeros(4))
        _, _, term, trunc, i_fk = env_fk.step(np.zeros(4))
        assert i_fk["fk_converged"] and 1 <= i_fk["fk_iterations"] <= 3 and i_fk["fk_residual"] <= 1e-12
        assert "fk_iterations" not in i_sim
        # The FK pose differs from the body's pose only by the loop-closure error (~1e-6 m).
        np.testing.assert_allclose(i_fk["x"], i_sim["x"], atol=1e-4)
        if term or trunc:
            break
    m = i_fk["episode_metrics"]
    assert m["fk_iterations_max"] <= 3 and m["fk_residual_max"] <= 1e-12
    assert set(controller_cost(env_fk, n_calls=20, repeats=1)) == {
        "target_tracking", "hybrid", "target_tracking+fk", "hybrid+fk"}
    assert set(controller_cost(env_sim, n_calls=20, repeats=1)) == {"target_tracking", "hybrid"}


def test_gravity_with_compensation_behaves_as_without_gravity():
    a = StewartPlaneEnv(controller="target_tracking", episode_length=1.0)
    b = StewartPlaneEnv(controller="target_tracking", episode_length=1.0, gravity=True)
    assert b.model.opt.gravity[2] == pytest.approx(-9.81)
    for env in (a, b):
        env.reset(seed=0)
        for _ in range(50):
            env.step(np.zeros(4))
    la, lb = a.episode_log(), b.episode_log()
    assert np.abs(lb["tau"] - la["tau"]).max() > 1.0   # b's legs carry the weight ...
    np.testing.assert_allclose(lb["x"], la["x"], atol=1e-4)   # ... and move the same
    np.testing.assert_allclose(lb["f"], la["f"], atol=1e-2)


# ----------------------------------------------------------------- the paper's experiment
def _episode(controller):
    """One 12 s episode on the default (compiled) inner loop, one physics step per agent step (the
    same physics as the default agent step with zero actions), so that J^-1 [v; omega] is checked
    against the simulated leg rates every 1 ms."""
    env = StewartPlaneEnv(controller=controller, agent_dt=0.001)
    env.reset(seed=0)
    plat, d = env.platform, env.data
    rate_err, leg_rate, leg_err = [], [], []
    zero = np.zeros(env.action_space.shape)
    while True:
        _, _, term, trunc, info = env.step(zero)
        p, R = env._true_pose()
        v = np.r_[d.qvel[0:3], R @ d.qvel[3:6]]
        qd = d.qvel[env._slide_dadr]
        rate_err.append(np.abs(plat.inverse_jacobian(p, R) @ v - qd).max())
        leg_rate.append(np.abs(qd).max())
        leg_err.append(info["leg_length_error"])
        if term or trunc:
            break
    return {"env": env, "info": info, "m": info["episode_metrics"], "log": env.episode_log(),
            "rate_err": np.array(rate_err), "leg_rate": np.array(leg_rate), "leg_err": np.array(leg_err),
            "terminated": term}


@pytest.fixture(scope="module")
def runs():
    return {c: _episode(c) for c in ("target_tracking", "hybrid")}


@pytest.mark.parametrize("controller", ["target_tracking", "hybrid"])
def test_episode_finishes_12_s_in_contact(runs, controller):
    r = runs[controller]
    assert not r["terminated"] and not r["info"]["diverged"]
    assert r["info"]["time"] == pytest.approx(12.0)
    assert r["m"]["n_samples"] == 12000
    assert (r["log"]["normal_force"][1000:] > 0).all()


@pytest.mark.parametrize("controller", ["target_tracking", "hybrid"])
def test_simulated_leg_lengths_equal_eq13_under_the_contact_load(runs, controller):
    r = runs[controller]
    assert r["leg_err"].max() < 1e-4            # the documented tolerance (measured ~3e-6 m)
    assert r["m"]["leg_length_error_max"] == pytest.approx(r["leg_err"].max())


@pytest.mark.parametrize("controller", ["target_tracking", "hybrid"])
def test_inverse_jacobian_maps_platform_velocity_to_simulated_leg_rates(runs, controller):
    """Residual = the connect constraints' velocity error: <= 5e-4 m/s in the initial transient
    (accelerations up to 0.6 m/s^2), <= 5e-5 m/s after 2 s, against leg rates up to 0.1 m/s."""
    r = runs[controller]
    assert r["leg_rate"].max() > 0.05
    assert r["rate_err"].max() < 5e-4
    assert r["rate_err"][2000:].max() < 5e-5


def test_target_tracking_with_paper_gains_tracks_x_and_holds_the_force(runs):
    m = runs["target_tracking"]["m"]
    # Steady state [2, 12] s: F_z 9.30 N mean, 0.78 N RMS error; x RMS error 6.4 cm (see README).
    assert abs(m["steady_force_mean"] - 10.0) < 1.0 and m["steady_force_rms_error"] < 1.0
    assert m["steady_x_rms_error"] < 0.08 and m["steady_x_max_error"] < 0.15
    f = runs["target_tracking"]["log"]["f"][2000:, 2]
    assert f.min() > 8.0 and f.max() < 11.0


def test_hybrid_control_tracks_x_and_holds_the_force(runs):
    m = runs["hybrid"]["m"]
    # Steady state [2, 12] s: F_z 9.993 N mean, 0.014 N RMS error; x RMS error 4 mm.
    assert abs(m["steady_force_mean"] - 10.0) < 0.05 and m["steady_force_rms_error"] < 0.05
    assert m["steady_x_rms_error"] < 0.006 and m["steady_x_max_error"] < 0.02


def test_hc_beats_tt_on_every_excited_axis_as_in_table_8(runs):
    hc, tt = runs["hybrid"]["m"], runs["target_tracking"]["m"]
    for key in ("position_sum_x", "position_sum_ry", "force_sum_z"):
        assert hc[key] < tt[key], key
    # The mirror symmetry y -> -y of Tables 6-7 leaves y, rx, rz unexcited (rounding only).
    for m in (hc, tt):
        for key in ("position_sum_y", "position_sum_rx", "position_sum_rz"):
            assert m[key] < 1e-8, key
