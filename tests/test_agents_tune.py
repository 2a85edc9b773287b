"""tt-tune: a tiny search writes a loadable gains YAML inside the search range; budget, scenario seeds,
sampler fallback and the gains file's checks."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.config import ConfigError
from agents.tune import load_gains, main, training_seeds, trials_path
from tt_envs.robots.puma.env import PumaWallEnv

REPO = Path(__file__).resolve().parents[1]
PUMA = REPO / "configs" / "train" / "puma_gains.yaml"
SHORT = ["--env-kwargs", "episode_length=0.2", "--quiet"]


@pytest.mark.parametrize("sampler, workers", [("tpe", 1), ("cmaes", 2)])  # cmaes is in the train extra
def test_tiny_search_writes_loadable_gains_in_range(tmp_path, sampler, workers):
    out = tmp_path / "puma.yaml"
    assert main(["--config", str(PUMA), "--episodes", "7", "--episodes-per-trial", "2", "--sampler", sampler,
                 "--workers", str(workers), "--seed", "3", "--out", str(out), *SHORT]) == 0
    doc = load_gains(out)
    assert doc["robot"] == "puma" and doc["env_id"] == "TargetTrack-PUMA-v0" and doc["controller"] == "target_tracking"
    assert doc["budget_episodes"] == 6 and doc["n_trials"] == 3 and doc["sampler"] == sampler and doc["seed"] == 3
    assert doc["env_kwargs"]["agent_dt"] == doc["env_kwargs"]["episode_length"] == 0.2
    assert "randomize" not in doc["env_kwargs"] and doc["env_kwargs"]["action_mode"] == "gains"
    nominal = PumaWallEnv.controllers["target_tracking"].nominal_gains
    decades = doc["gain_decades"]
    for name, value in doc["gains"].items():
        assert nominal[name] * 10 ** -decades <= value * (1 + 1e-9)
        assert value <= nominal[name] * 10 ** decades * (1 + 1e-9)
    history = json.loads(trials_path(out).read_text())
    trials = history["trials"]
    assert len(trials) == 3 and all(len(t["costs"]) == 2 for t in trials)
    assert doc["objective"] == pytest.approx(min(t["objective"] for t in trials))
    # fixed scenarios: every trial on the same training seeds
    assert all(t["seeds"] == trials[0]["seeds"] for t in trials)
    if sampler == "tpe":
        assert trials[0]["log10_multipliers"] == {n: 0.0 for n in doc["gains"]}  # the paper's gains first
    assert not list(tmp_path.glob(".*.tmp"))


def test_fresh_scenarios_and_budget_from_a_training_summary(tmp_path):
    summary = tmp_path / "train_summary.json"
    summary.write_text(json.dumps({"episodes": 4}))
    out = tmp_path / "g.yaml"
    assert main(["--config", str(PUMA), "--budget-from", str(summary), "--episodes-per-trial", "2",
                 "--sampler", "tpe", "--scenarios", "fresh", "--workers", "1", "--out", str(out), *SHORT]) == 0
    trials = json.loads(trials_path(out).read_text())["trials"]
    assert len(trials) == 2 and trials[0]["seeds"] != trials[1]["seeds"]
    assert load_gains(out)["scenarios"] == "fresh"


def test_tuning_seeds_are_a_stream_of_their_own():
    a = training_seeds(0, 8)
    assert a == training_seeds(0, 8) and a != training_seeds(1, 8)
    assert not set(a) & set(range(1000))  # never the training workers' seed + i


def test_cmaes_missing_falls_back_to_tpe(tmp_path, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "cmaes" else real(name, *a))
    out = tmp_path / "g.yaml"
    with pytest.warns(UserWarning, match="cmaes"):
        assert main(["--config", str(PUMA), "--episodes", "2", "--episodes-per-trial", "1", "--sampler", "cmaes",
                     "--workers", "1", "--out", str(out), *SHORT]) == 0
    doc = load_gains(out)
    assert doc["sampler"] == "tpe" and doc["sampler_requested"] == "cmaes"


def test_bad_requests_exit_2_with_a_message(tmp_path, capsys):
    residual = REPO / "configs" / "train" / "puma_residual.yaml"
    assert main(["--config", str(residual), "--episodes", "4", "--out", str(tmp_path / "g.yaml")]) == 2
    assert "action_mode must be 'gains'" in capsys.readouterr().err
    assert main(["--config", str(PUMA), "--out", str(tmp_path / "g.yaml")]) == 2
    assert "no budget" in capsys.readouterr().err
    assert main(["--config", str(PUMA), "--episodes", "3", "--episodes-per-trial", "4"]) == 2
    assert "less than one trial" in capsys.readouterr().err


GOOD = {"robot": "puma", "env_id": "TargetTrack-PUMA-v0", "controller": "target_tracking",
        "gains": {"kp": 100.0, "ki": 1.0, "kd": 0.2, "c1": 5000.0, "c2": 10.0},
        "env_kwargs": {"controller": "target_tracking", "action_mode": "gains", "agent_dt": 15.0,
                       "episode_length": 15.0},
        "source": "test", "budget_episodes": 10, "objective": 1.0, "sampler": "tpe", "seed": 0}


@pytest.mark.parametrize("change, match", [
    # The one gains reader (agents/gains.py) names file:line, the gain and the value.
    ({"gains": {"kp": -1.0}}, r"g.yaml:\d+: gains.kp=-1.0 is not allowed: must be finite, >= 0"),
    ({"gains": {"kq": 1.0}}, r"unknown gain\(s\) \['kq'\] for controller 'target_tracking'"),
    ({"env_id": "TargetTrack-Planar-v0"}, "is not robot 'puma'"),
    ({"robot": "scara"}, "robot='scara'"),
    ({"budget_episodes": -3}, "budget_episodes=-3"),
    ({"colour": 1}, r"unknown key\(s\) \['colour'\]"),
    ({"env_kwargs": {"randomize": True}}, "must not contain randomize"),
])
def test_load_gains_rejects_bad_files(tmp_path, change, match):
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump({**GOOD, **change}))
    with pytest.raises(ConfigError, match=match):
        load_gains(path)
    path.write_text(yaml.safe_dump({k: v for k, v in GOOD.items() if k != "seed"}))
    with pytest.raises(ConfigError, match=r"missing key\(s\) \['seed'\]"):
        load_gains(path)


def test_load_gains_accepts_a_good_file(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    assert load_gains(path)["gains"]["c1"] == 5000.0
    assert np.isfinite(load_gains(path)["objective"])
