"""tt-curves and the learning-curve records of tt-train: evaluation before training, training episodes,
safety terminations and wall time per evaluation, resumable multi-seed training, the search on
validation scenarios, the report (table, JSON, figure) and the action-space configs' shared budget."""

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.config import load_config
from agents.stats import bootstrap
from agents.train import main as train_main
from studies import curves
from tests.test_agents_train import EPISODE, short_heldout

REPO = Path(__file__).resolve().parents[1]
MODES = curves.MODE_ORDER
#: The study's configs: every mode with PPO (``ROBOT_MODE``) and SAC (``ROBOT_MODE_sac``).
STUDY = [REPO / "configs" / "train" / f"{robot}_{mode}{suffix}.yaml" for robot in ("puma", "planar")
         for mode in MODES for suffix in ("", "_sac")]
BUDGET = {"PPO": 1000, "SAC": 200}
EVERY = {"PPO": 50, "SAC": 20}  # simulated episodes between held-out evaluations
TINY = ["hyperparameters.n_steps=30", "hyperparameters.batch_size=30", "eval.eval_freq=30", "checkpoint_freq=30",
        "n_envs=1"]


def tiny_sets(heldout: Path, total: int = 60) -> list[str]:
    return [*TINY, f"eval.heldout={heldout}", f"total_timesteps={total}", f"env_kwargs.episode_length={EPISODE}"]


def test_study_configs_share_one_budget_and_setting():
    """Every mode spends its algorithm's simulated time (PPO 1000 episodes of 15 s, SAC 200), evaluates
    before training, trains on the bounded reward, and the per-step modes of one algorithm share the agent
    step, observation and settings but for the searched two."""
    per_step: dict[str, list] = {"PPO": [], "SAC": []}
    for path in STUDY:
        cfg = load_config(path)
        kw, algo = cfg["env_kwargs"], cfg["algorithm"]
        assert algo == ("SAC" if path.stem.endswith("_sac") else "PPO")
        assert cfg["total_timesteps"] * kw["agent_dt"] / kw["episode_length"] == pytest.approx(BUDGET[algo])
        assert kw["randomize"] is True and cfg["eval"]["at_start"] is True
        assert cfg["eval"]["eval_freq"] * kw["agent_dt"] / kw["episode_length"] == pytest.approx(EVERY[algo])
        assert cfg["reward_floor"] is None and cfg["reward_cap"] > 0
        if algo == "PPO":  # PPO stops after a whole rollout: the overshoot past the budget stays under 0.5 %.
            rollout = cfg["hyperparameters"]["n_steps"] * cfg["n_envs"]
            assert -cfg["total_timesteps"] % rollout < 0.005 * cfg["total_timesteps"]
        else:
            assert cfg["hyperparameters"]["learning_starts"] == 0
        if not path.stem.removesuffix("_sac").endswith("gains_episode"):
            assert kw["agent_dt"] == 0.02
            hp = {k: v for k, v in cfg["hyperparameters"].items() if k != "learning_rate"}
            pk = {k: v for k, v in cfg["policy_kwargs"].items() if k != "log_std_init"}
            per_step[algo].append((hp, pk, cfg["n_envs"], cfg["normalize"]))
        else:
            assert kw["agent_dt"] == kw["episode_length"]
    for rows in per_step.values():
        assert len(rows) == 12 and all(p == rows[0] for p in rows)
    modes = {p.stem.split("_", 1)[1]: load_config(p)["env_kwargs"] for p in STUDY if p.stem.startswith("puma")}
    assert modes["torque"]["action_mode"] == "torque"
    assert (modes["residual_tt"]["action_mode"], modes["residual_tt"]["controller"]) == ("residual", "target_tracking")
    assert (modes["residual_hc"]["action_mode"], modes["residual_hc"]["controller"]) == ("residual", "hybrid")


def test_curve_records_start_evaluation_and_safety_terminations(tmp_path):
    heldout = short_heldout(tmp_path, "puma")
    cfg = REPO / "configs" / "train" / "puma_residual_tt.yaml"
    out = tmp_path / "safe"
    assert train_main(["--config", str(cfg), "--out", str(out), "--quiet", "--set", *tiny_sets(heldout)]) == 0
    with np.load(out / "eval" / "evaluations.npz") as ev:
        assert list(ev["timesteps"]) == [0, 30, 60]  # the untrained policy first
        assert list(ev["episodes"]) == [0, 2, 4]  # 15 agent steps per 0.3 s episode
        assert list(ev["safety_terminations"]) == [0, 0, 0]  # episodes end by truncation only
        wall = ev["train_wall_s"]
        assert np.all(np.diff(wall) > 0) and wall[0] >= 0
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary["safety_terminations"] == 0 and summary["train_wall_time_s"] <= summary["wall_time_s"]

    # A force limit just above the desired force (10 N, no randomisation): every episode ends on its first
    # step by the limit, so every finished episode is a safety termination. (No held-out evaluation: its
    # scenarios start the tool deeper in the surface than this limit allows, and the env refuses them.)
    out = tmp_path / "unsafe"
    assert train_main(["--config", str(cfg), "--out", str(out), "--quiet", "--set", *tiny_sets(heldout), "eval=null",
                       "--env-kwargs", "randomize=false", "force_limit=11.0"]) == 0
    summary = json.loads((out / "train_summary.json").read_text())
    assert summary["episodes"] == summary["timesteps"] == 60
    assert summary["safety_terminations"] == 60


def test_train_seeds_resumes_and_skips(tmp_path, capsys):
    heldout = short_heldout(tmp_path, "puma")
    cfg = REPO / "configs" / "train" / "puma_gains_step.yaml"
    root = tmp_path / "runs"
    first = curves.train_seeds(cfg, [0, 1], root, sets=tiny_sets(heldout, 30), quiet=True)
    assert [s["timesteps"] for s in first] == [30, 30]
    # Longer budget: both seeds continue from their checkpoint, their earlier curve points kept.
    again = curves.train_seeds(cfg, [0, 1], root, sets=tiny_sets(heldout, 60), quiet=True)
    assert [s["resumed_from_timesteps"] for s in again] == [30, 30]
    for seed, summary in zip((0, 1), again, strict=True):
        run = curves.load_run(root / "puma_gains_step" / f"seed{seed}")
        assert run.timesteps == [0, 30, 60] and run.seed == seed
        assert run.train_episodes == [0.0, 2.0, 4.0] and summary["episodes"] == 4
        assert run.sim_episodes == pytest.approx([0.0, 30 * 0.02 / EPISODE, 60 * 0.02 / EPISODE])
    capsys.readouterr()
    curves.train_seeds(cfg, [0], root, sets=tiny_sets(heldout, 60), quiet=True)
    assert "is finished" in capsys.readouterr().err
    assert curves.find_runs(root).keys() == {"puma_gains_step"}


def _baselines(path: Path, **values: float) -> Path:
    base = {"robot": "puma", "env_id": "TargetTrack-PUMA-v0", "heldout": None, "paper_hc": 1.0, "paper_tt": 2.0,
            "tuned_hc": 0.9, "tuned_tt": 0.8, "best_constant": 0.8, "floor": 0.5, "tuned_hc_episodes": 768,
            "tuned_tt_episodes": 768, **values}
    path.write_text(json.dumps({"robots": [base]}))
    return path


def test_report_from_runs(tmp_path):
    heldout = short_heldout(tmp_path, "puma")
    root = tmp_path / "runs"
    for mode in ("residual_tt", "gains_episode"):
        cfg = REPO / "configs" / "train" / f"puma_{mode}.yaml"
        total = 60 if mode != "gains_episode" else 4
        sets = [*tiny_sets(heldout, total)]
        if mode == "gains_episode":
            sets += ["eval.eval_freq=2", "checkpoint_freq=2", "hyperparameters.n_steps=2",
                     "hyperparameters.batch_size=2"]
        curves.train_seeds(cfg, [0, 1], root, sets=sets, quiet=True)
    runs = curves.find_runs(root)
    # Thresholds placed between the measured points, so the expected reach is known independently.
    tt = runs["puma_residual_tt"]
    target = sorted(tt[0].mean_cost)[1]
    bpath = _baselines(tmp_path / "b.json", heldout=str(heldout), paper_tt=target, best_constant=0.01)
    res = curves.report(root, bpath, tmp_path / "out")
    rows = {r["name"]: r for r in res["rows"]}
    row = rows["puma_residual_tt"]
    expect = [next((x for x, c in zip(r.sim_episodes, r.mean_cost, strict=True) if c <= target), None) for r in tt]
    assert row["episodes_to_paper_tt"] == expect and expect[0] is not None
    assert row["episodes_to_near_best"] == [None, None]  # 0.0105 is out of reach
    table = np.array([r.final_costs for r in tt])
    assert row["final_mean"] == pytest.approx(table.mean())
    lo, hi = row["final_ci95"]
    assert lo <= row["final_mean"] <= hi
    assert row["budget_sim_episodes"] == pytest.approx(60 * 0.02 / EPISODE)
    assert rows["puma_gains_episode"]["budget_sim_episodes"] == pytest.approx(4)
    md = (tmp_path / "out" / "curves.md").read_text()
    assert "| residual_tt | PPO | 2 |" in md and "| gains_episode | PPO | 2 |" in md and "not in" in md
    assert rows["puma_residual_tt"]["improved"] == (row["final_mean"] < row["untrained_mean"] and hi
                                                     < row["untrained_mean"])
    # The peak-force ratio from the runs' own summaries and the held-out file, computed here again.
    desired = {sc["name"]: sc["desired_force"] for sc in yaml.safe_load(heldout.read_text())["scenarios"]}
    ratios = [p["max_normal_force"] / desired[p["name"]] for r in tt for p in
              json.loads((Path(r.run) / "train_summary.json").read_text())["final_heldout"]["per_scenario"]]
    assert row["final_peak_force_ratio"] == pytest.approx(
        {"median": np.median(ratios), "min": min(ratios), "max": max(ratios)}, rel=1e-12)
    assert row["final_below_desired_force"] == sum(x < 1 for x in ratios)
    assert f"({row['final_below_desired_force']} of {row['heldout_episodes']}) |" in md
    assert (tmp_path / "out" / "curves_puma.png").stat().st_size > 10_000
    again = json.loads((tmp_path / "out" / "curves.json").read_text())
    assert again["rows"][0]["final_mean"] == res["rows"][0]["final_mean"]
    # A robot with baselines but no runs yet (a study trained in legs): said so, and no figure, not a stale one.
    doc = json.loads(bpath.read_text())
    doc["robots"].append({**doc["robots"][0], "robot": "planar", "env_id": "TargetTrack-Planar-v0"})
    bpath.write_text(json.dumps(doc))
    (tmp_path / "out" / "curves_planar.png").write_bytes(b"an older run's figure")
    curves.report(root, bpath, tmp_path / "out")
    assert "## planar\n\nNo finished runs yet." in (tmp_path / "out" / "curves.md").read_text()
    assert not (tmp_path / "out" / "curves_planar.png").exists()


def test_search_scores_on_validation_scenarios(tmp_path):
    cfg = REPO / "configs" / "train" / "puma_gains_episode.yaml"
    grid = curves.parse_grid(["policy_kwargs.log_std_init=-1.0,-0.5"])
    # 2 simulated episodes per candidate; eval off in the candidates (the held-out set plays no part).
    res = curves.search(cfg, grid, 2, tmp_path / "s", validation=2)
    assert [c["point"] for c in res["candidates"]] == [{"policy_kwargs.log_std_init": -1.0},
                                                      {"policy_kwargs.log_std_init": -0.5}]
    for c in res["candidates"]:
        cfg_used = yaml.safe_load((Path(c["run"]) / "config.yaml").read_text().split("\n", 1)[1])
        assert cfg_used["eval"] is None and cfg_used["total_timesteps"] == 2
        assert len(c["validation_costs"]) == 2
        # Independent re-evaluation of a candidate on the same validation seeds gives the same costs.
        assert curves.validation_costs(Path(c["run"]), 2) == c["validation_costs"]
    assert res["chosen"] == min(res["candidates"], key=lambda c: c["validation_mean"])["point"]
    assert "| -1 |" in curves.search_markdown([res]) or "| -0.5 |" in curves.search_markdown([res])


def test_bootstrap_interval_holds_the_mean():
    rng = np.random.default_rng(0)
    table = rng.normal(1.0, 0.1, size=(3, 20))
    lo, hi = bootstrap(table)
    assert lo < table.mean() < hi and hi - lo < 0.2
    with pytest.raises(ValueError, match="shape"):
        bootstrap(np.array([1.0, 2.0]))


@pytest.mark.parametrize("argv, match", [
    (["report", "--runs", "/nonexistent/runs"], "no such directory"),
    (["search", "--config", "configs/train/puma_torque.yaml", "--grid", "learning_rate", "--episodes", "1"],
     "expected KEY=V1,V2"),
    (["search", "--config", "configs/train/puma_torque.yaml", "--grid", "a=1", "--episodes", "0"], "--episodes=0"),
    (["baselines", "--robot", "ur5"], "not a robot"),
    (["train", "--config", "configs/train/nope.yaml"], "nope.yaml"),
])
def test_cli_refuses_bad_input(argv, match, capsys, tmp_path):
    if argv[0] == "report":
        argv = [*argv, "--baselines", str(_baselines(tmp_path / "b.json")), "--out", str(tmp_path / "o")]
    assert curves.main(argv) == 2
    assert match in capsys.readouterr().err


def test_report_refuses_runs_without_curves(tmp_path, capsys):
    run = tmp_path / "runs" / "x" / "seed0"
    run.mkdir(parents=True)
    (run / "train_summary.json").write_text("{}")
    (run / "config.yaml").write_text("name: x\n")
    assert curves.main(["report", "--runs", str(tmp_path / "runs"), "--baselines", str(_baselines(tmp_path / "b.json")),
                        "--out", str(tmp_path / "o")]) == 2
    assert "evaluations.npz is missing" in capsys.readouterr().err


def test_curves_are_deterministic_under_the_seed(tmp_path):
    """Two runs of one config and seed give the same held-out curve, point for point (training draws and the
    evaluations' sensor noise are both seeded)."""
    heldout = short_heldout(tmp_path, "puma")
    cfg = REPO / "configs" / "train" / "puma_gains_step.yaml"
    results = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert train_main(["--config", str(cfg), "--out", str(out), "--quiet", "--set", *tiny_sets(heldout)]) == 0
        with np.load(out / "eval" / "evaluations.npz") as ev:
            results.append((ev["timesteps"].copy(), ev["results"].copy(), ev["episodes"].copy()))
    for x, y in zip(*results, strict=True):
        np.testing.assert_array_equal(x, y)
    # The curve moves with the policy: the untrained and the trained points differ.
    assert not np.array_equal(results[0][1][0], results[0][1][-1])


def test_the_training_script_runs_every_study_config():
    """scripts/train_action_spaces.sh trains every study config: 3 seeds on the PUMA, 1 on the planar arm."""
    import re

    text = (REPO / "scripts" / "train_action_spaces.sh").read_text()
    jobs = re.findall(r'\b((?:puma|planar)_[a-z_]+):"?([0-9][0-9 ]*)"?', text)
    seeds = {name: s.split() for name, s in jobs}
    assert len(seeds) == len(jobs), "a config is listed twice"
    assert set(seeds) == {p.stem for p in STUDY}
    for name, s in seeds.items():
        assert s == (["0", "1", "2"] if name.startswith("puma") else ["0"]), name


@pytest.mark.parametrize("runs, results", [("models/action-spaces", "results/action-spaces"),
                                           ("models/panda", "results/panda-learning")])
def test_the_committed_learning_tables_are_what_the_committed_runs_give(tmp_path, runs, results, monkeypatch):
    """``make eval``'s ``tt-curves report`` (no simulation) remakes the committed table and JSON rows from the
    committed runs and baselines, number for number."""
    monkeypatch.chdir(REPO)  # the JSON names each run by the path it was read from, as make eval does
    res = curves.report(Path(runs), Path(results) / "baselines.json", tmp_path)
    assert (tmp_path / "curves.md").read_text() == (REPO / results / "curves.md").read_text()
    committed = json.loads((REPO / results / "curves.json").read_text())
    assert json.loads(json.dumps(res["rows"])) == committed["rows"]
