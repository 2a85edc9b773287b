"""tt-train: config validation, a smoke run of every shipped config, resume, checkpoints, atomic saves,
and the trained-policy bundle (load_trained_policy)."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import tt_envs
from agents.checkpoints import latest_checkpoint, save_checkpoint, save_model
from agents.config import ConfigError, load_config, validate
from agents.heldout import evaluate_heldout, evaluate_trained
from agents.policy import load_trained_policy
from agents.train import main
from tt_envs.scenarios import load_heldout

gym.register_envs(tt_envs)
REPO = Path(__file__).resolve().parents[1]
TRAIN_CONFIGS = sorted((REPO / "configs" / "train").glob("*.yaml"))
EPISODE = 0.3  # s: smoke runs use short episodes (training and the held-out copy)


def short_heldout(tmp_path: Path, robot: str, n: int = 2, episode_length: float = EPISODE) -> Path:
    """The first ``n`` scenarios of a held-out set (a robot's, or ``ROBOT-FAMILY``), with short episodes
    (tests only)."""
    hs = load_heldout(robot)
    scenarios = []
    for sc in hs.scenarios[:n]:
        # A family's bursts and force steps after the short episode's end are refused (they would never act).
        sc = dict(sc)
        for key, at in (("force_bursts", "start"), ("force_steps", "time")):
            if key in sc:
                sc[key] = [r for r in sc[key] if r[at] < episode_length and r.get("start", 0.0) + r.get(
                    "duration", 0.0) < episode_length]
        scenarios.append(sc)
    doc = {"heldout": f"{robot}-short", "env_id": hs.env_id,
           "env_kwargs": {**hs.env_kwargs, "episode_length": episode_length}, "scenarios": scenarios}
    path = tmp_path / f"{robot}-short.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def robot_of(cfg_path: Path) -> str:
    env_id = yaml.safe_load(cfg_path.read_text())["env_id"]
    return {v: k for k, v in tt_envs.scenarios.ROBOT_ENV_IDS.items()}[env_id]


def heldout_of(cfg_path: Path) -> str:
    """The held-out set of a config's family (``randomize``: True is the stationary family)."""
    family = yaml.safe_load(cfg_path.read_text())["env_kwargs"]["randomize"]
    return tt_envs.scenarios.heldout_name(robot_of(cfg_path), "stationary" if family is True else family)


def smoke_args(cfg_path: Path, out: Path, heldout: Path, timesteps: int, *extra: str) -> list[str]:
    return ["--config", str(cfg_path), "--timesteps", str(timesteps), "--n-envs", "1", "--out", str(out), "--quiet",
            "--env-kwargs", f"episode_length={EPISODE}", "--set", f"eval.heldout={heldout}", *extra]


def test_shipped_configs_are_valid_and_documented():
    names = {p.stem for p in TRAIN_CONFIGS}
    assert {"puma_gains", "planar_gains", "stewart_gains", "puma_residual"} <= names
    for path in TRAIN_CONFIGS:
        cfg = load_config(path)
        assert cfg["name"] == path.stem
        assert path.read_text().startswith("#"), f"{path.name} needs a header comment"
        assert cfg["eval"]["heldout"] == heldout_of(path)
        kw = cfg["env_kwargs"]
        if path.stem.endswith("_gains"):
            assert kw["randomize"] is True
            assert kw["action_mode"] == "gains" and kw["agent_dt"] == kw["episode_length"]
        if path.stem.endswith("_schedule"):
            # Gain schedules: every agent step (20-100 ms), slew-limited, with the adapt block and its history.
            assert kw["action_mode"] == "gains" and 0.02 <= kw["agent_dt"] <= 0.1
            assert kw["gain_rate_limit"] > 0 and kw["adaptation_obs"] is True and kw["obs_history"] >= 1


@pytest.mark.parametrize("cfg_path", TRAIN_CONFIGS, ids=lambda p: p.stem)
def test_smoke_train_save_reload_evaluate(tmp_path, cfg_path):
    heldout = short_heldout(tmp_path, heldout_of(cfg_path))
    out = tmp_path / "run"
    # Two rollouts of the config's own n_steps (one env): two PPO updates with its own hyperparameters, an
    # evaluation and a checkpoint after each. An episode-level config's agent step is a whole episode, so
    # a fixed count of a few thousand steps cost it thousands of episodes for no more coverage.
    # SAC: four of its own update periods (train_freq steps of the one env each) per half.
    cfg = load_config(cfg_path)
    assert cfg["algorithm"] in ("PPO", "SAC"), "a smoke budget for another algorithm needs its own rule here"
    half = int(cfg["hyperparameters"]["n_steps"] if cfg["algorithm"] == "PPO" else
               4 * cfg["hyperparameters"].get("train_freq", 1))
    total = 2 * half
    assert main(smoke_args(cfg_path, out, heldout, total, "--set", f"eval.eval_freq={half}",
                           f"checkpoint_freq={half}")) == 0
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "train_summary.json", "eval/evaluations.npz"):
        assert (out / name).is_file(), name
    assert any((out / "tb").rglob("events.out.tfevents.*"))
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary["timesteps"] >= total and summary["episodes"] > 0 and summary["wall_time_s"] > 0
    assert np.isfinite(summary["final_heldout_mean_cost"]) and summary["final_heldout"]["n_scenarios"] == 2
    with np.load(out / "eval" / "evaluations.npz") as ev:
        start = [0] if cfg["eval"]["at_start"] else []  # the untrained policy first
        assert list(ev["timesteps"][:len(start) + 2]) == [*start, half, total] and ev["results"].shape[1] == 2
    assert latest_checkpoint(out / "checkpoints").steps == summary["timesteps"]

    policy = load_trained_policy(out)
    assert policy.env_id == yaml.safe_load(cfg_path.read_text())["env_id"] and "randomize" not in policy.env_kwargs
    env = gym.make(policy.env_id, **{**policy.env_kwargs, "episode_length": EPISODE})
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1.0)
    batch, _ = policy.predict(np.stack([obs, obs, obs]))
    assert batch.shape == (3, *env.action_space.shape) and np.allclose(batch[0], action, atol=1e-6)  # float32 sums
    # One held-out scenario end to end, through the same path tt-train's summary uses.
    hs = load_heldout(heldout)
    agent_dt = min(policy.env_kwargs["agent_dt"], EPISODE)
    res = evaluate_heldout(policy, policy.env_id, {**policy.env_kwargs, **hs.env_kwargs, "agent_dt": agent_dt},
                           hs.scenarios[:1])
    assert res["n_scenarios"] == 1 and np.isfinite(res["mean_cost"])
    # The summary's held-out cost is the bundle's, reproducibly.
    again = evaluate_trained(policy, str(heldout))
    assert again["mean_cost"] == pytest.approx(summary["final_heldout_mean_cost"], rel=1e-9)


ALGO_SETS = {
    "PPO": ["hyperparameters.n_steps=32", "hyperparameters.batch_size=32"],
    "SAC": ["algorithm=SAC", "hyperparameters={learning_starts: 16, batch_size: 16, buffer_size: 1000}"],
}


@pytest.mark.parametrize("algo", sorted(ALGO_SETS))
def test_resume_continues_timesteps_episodes_and_evaluations(tmp_path, algo):
    cfg = REPO / "configs" / "train" / "puma_gains.yaml"
    heldout = short_heldout(tmp_path, "puma", n=1)
    out = tmp_path / "run"
    args = smoke_args(cfg, out, heldout, 128, "--set", "checkpoint_freq=64", "eval.eval_freq=64", *ALGO_SETS[algo])
    assert main(args) == 0
    if algo == "SAC":  # off-policy: the newest checkpoint keeps the replay buffer (and only the newest)
        assert [p.name for p in (out / "checkpoints").glob("replay_buffer_*")] == ["replay_buffer_128_steps.pkl"]
    first = json.loads((out / "train_summary.json").read_text())
    assert first["timesteps"] == 128
    # Same config, longer: continues from the 128-step checkpoint.
    args[args.index("--timesteps") + 1] = "256"
    assert main([*args, "--resume"]) == 0
    second = json.loads((out / "train_summary.json").read_text())
    assert second["timesteps"] == 256 and second["resumed_from_timesteps"] == 128
    if algo == "SAC":
        assert [p.name for p in (out / "checkpoints").glob("replay_buffer_*")] == ["replay_buffer_256_steps.pkl"]
    assert second["episodes"] == 256  # one agent step per episode: every step ends one
    assert second["wall_time_s"] > first["wall_time_s"]
    with np.load(out / "eval" / "evaluations.npz") as ev:
        assert list(ev["timesteps"]) == [64, 128, 192, 256]
    assert load_trained_policy(out).model.num_timesteps == 256
    # A checkpoint's zip loads too (with its own VecNormalize statistics).
    assert load_trained_policy(out / "checkpoints" / "model_64_steps.zip").model.num_timesteps == 64


def test_run_dir_guards(tmp_path, capsys):
    cfg = REPO / "configs" / "train" / "puma_gains.yaml"
    heldout = short_heldout(tmp_path, "puma", n=1)
    out = tmp_path / "run"
    assert main(smoke_args(cfg, out, heldout, 64, "--resume")) == 2
    assert "no complete checkpoint" in capsys.readouterr().err
    args = smoke_args(cfg, out, heldout, 64, "--set", "hyperparameters.n_steps=32", "hyperparameters.batch_size=32")
    assert main(args) == 0
    assert main(args) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main([*args, "--resume"]) == 2  # 64 steps done already
    assert "already >= total_timesteps" in capsys.readouterr().err
    assert main([*args, "--resume", "--timesteps", "128", "--seed", "5"]) == 2
    assert "config differs" in capsys.readouterr().err
    assert main([*args, "--overwrite"]) == 0


BASE = {"name": "t", "env_id": "TargetTrack-PUMA-v0", "env_kwargs": {"agent_dt": 15.0}, "algorithm": "PPO",
        "total_timesteps": 100}


@pytest.mark.parametrize("change, match", [
    ({"colour": "red"}, r"unknown key\(s\) \['colour'\]"),
    ({"algorithm": "A2C"}, r"algorithm='A2C' is not allowed; choose one of \['PPO', 'SAC'\]"),
    ({"total_timesteps": "many"}, "total_timesteps='many' must be a positive integer"),
    ({"n_envs": 0}, "n_envs=0 must be a positive integer"),
    ({"env_id": "TargetTrack-Nope-v0"}, "env_id='TargetTrack-Nope-v0' is not allowed"),
    ({"env_kwargs": {"wall_colour": 1}}, "rejected by the environment.*wall_colour"),
    ({"env_kwargs": {"action_mode": "telepathy"}}, "action_mode='telepathy'"),
    ({"hyperparameters": {"n_step": 64}}, "'n_step' is not an argument of PPO"),
    ({"hyperparameters": {"n_steps": 6.4}}, "n_steps=6.4 must be an integer"),
    ({"hyperparameters": {"learning_rate": "fast"}}, "learning_rate='fast' must be a finite number"),
    ({"hyperparameters": {"seed": 3}}, "set by tt-train itself"),
    ({"algorithm": "SAC", "hyperparameters": {"n_epochs": 3}}, "'n_epochs' is not an argument of SAC"),
    ({"policy": "CnnPolicy"}, "policy='CnnPolicy' is not allowed"),
    ({"policy_kwargs": {"activation_fn": "sigmoidish"}}, "activation_fn='sigmoidish' is not allowed"),
    ({"policy_kwargs": {"net_arch": [64, "x"]}}, "net_arch"),
    ({"normalize": {"norm_obs": "yes"}}, "normalize.norm_obs='yes' must be true or false"),
    ({"normalize": {"clip": 5}}, r"normalize: unknown key\(s\) \['clip'\]"),
    ({"eval": {"eval_freq": 10}}, "eval: missing 'heldout'"),
    ({"eval": {"heldout": "puma", "eval_freq": -1}}, "eval.eval_freq=-1"),
    ({"tune": {"sampler": "grid"}}, "tune.sampler='grid' is not allowed"),
])
def test_config_errors_name_the_bad_value(change, match):
    with pytest.raises(ConfigError, match=match):
        validate({**BASE, **change})


def test_missing_key_yaml_errors_and_float_parsing(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text("name: t\nenv_id: TargetTrack-PUMA-v0\nalgorithm: PPO\ntotal_timesteps: 10\n")
    with pytest.raises(ConfigError, match=r"missing required key\(s\) \['env_kwargs'\]"):
        load_config(path)
    path.write_text("name: [unclosed\n")
    assert main(["--config", str(path)]) == 2
    assert "not valid YAML" in capsys.readouterr().err
    path.write_text(yaml.safe_dump(BASE) + "hyperparameters: {learning_rate: 3e-4}\n")
    assert load_config(path)["hyperparameters"]["learning_rate"] == pytest.approx(3e-4)  # YAML 1.1 reads a str
    assert main(["--config", str(path), "--set", "algorithm=DQN"]) == 2
    assert "algorithm='DQN' is not allowed" in capsys.readouterr().err
    assert main(["--config", str(path), "--set", "oops"]) == 2
    assert "must look like KEY=VALUE" in capsys.readouterr().err


def test_heldout_for_the_wrong_env_is_rejected(tmp_path, capsys):
    cfg = REPO / "configs" / "train" / "puma_gains.yaml"
    heldout = short_heldout(tmp_path, "planar", n=1)
    assert main(smoke_args(cfg, tmp_path / "run", heldout, 64)) == 2
    assert "held-out set of TargetTrack-Planar-v0" in capsys.readouterr().err


class _FailingModel:
    num_timesteps = 7

    def save(self, fh):
        fh.write(b"partial zip")
        raise OSError("disk full")


def test_saves_are_atomic_and_incomplete_checkpoints_are_skipped(tmp_path):
    target = tmp_path / "model.zip"
    target.write_bytes(b"old model")
    with pytest.raises(OSError, match="disk full"):
        save_model(_FailingModel(), target)
    assert target.read_bytes() == b"old model"
    assert [p.name for p in tmp_path.iterdir()] == ["model.zip"]  # no temporary file left behind

    ckpt = tmp_path / "checkpoints"
    with pytest.raises(OSError):
        save_checkpoint(ckpt, _FailingModel(), None, {"episodes": 1})
    assert latest_checkpoint(ckpt) is None
    ckpt.mkdir(exist_ok=True)
    (ckpt / "model_9_steps.zip").write_bytes(b"no state file: interrupted")
    assert latest_checkpoint(ckpt) is None
    (ckpt / "model_5_steps.zip").write_bytes(b"x")
    (ckpt / "state_5_steps.json").write_text('{"episodes": 3, "num_timesteps": 5}')
    found = latest_checkpoint(ckpt)
    assert found.steps == 5 and found.state["episodes"] == 3 and found.vecnormalize is None


def test_reward_floor_applies_to_the_learner_only():
    from agents.envs import make_vec_env
    from tt_envs.wrappers import EnvFactory

    venv = make_vec_env([EnvFactory("Pendulum-v1")], reward_floor=-0.5)
    monitor = venv.venv  # VecMonitor, below the floor: it records the true rewards
    venv.seed(0)
    venv.reset()
    seen = []
    for _ in range(30):
        _, rewards, _, _ = venv.step(np.array([[2.0]], dtype=np.float32))
        seen.append(float(rewards[0]))
    assert min(seen) >= -0.5 and monitor.episode_returns[0] < -0.5 * 30
    venv.close()
    with pytest.raises(ConfigError, match="reward_floor=5 must be null or a negative number"):
        validate({**BASE, "reward_floor": 5})
