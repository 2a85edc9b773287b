"""tt-headroom (studies/headroom/): one tiny planar cell run through the CLI, then the identities it must hold
(warm starts never lose, the best constant is what its gains give on the held-out set, the floor's formula),
the files, resuming, the table from JSON alone and the checks at the door."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401
from agents.tune import run_episode
from studies.headroom import cells, cli, episodes, report, search
from tt_envs.families import FAMILIES
from tt_envs.scenarios import load_heldout

TINY = ["--robots", "planar", "--families", "stationary", "--budget", "12", "--per-trial", "2", "--first", "2",
        "--oracle-trials", "3", "--schedule-trials", "3", "--quiet"]


@pytest.fixture(scope="module")
def cell_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("headroom")
    assert cli.main(["run", *TINY, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def cell(cell_dir) -> dict:
    return json.loads((cell_dir / "cells" / "planar-stationary.json").read_text())


def _no_simulation(monkeypatch):
    def boom(*_a, **_k):
        raise AssertionError("simulated an episode")

    monkeypatch.setattr(episodes, "run_task", boom)
    monkeypatch.setattr(cli, "run_cell", boom)


def test_map_files_and_fields(cell_dir, cell):
    rows = json.loads((cell_dir / "headroom.json").read_text())
    assert len(rows) == 1
    row = rows[0]
    for f in report.MAP_FIELDS:
        assert f in row
    assert (row["robot"], row["family"], row["agent"]) == ("planar", "stationary", None)
    assert row["best_constant_law"] in cells.LAWS
    assert set(cell["laws"]) == set(cells.LAWS)  # both laws searched and reported
    for law in cells.LAWS:
        d = cell["laws"][law]
        assert len(d["heldout_costs"]) == cell["n_heldout"] == 20
        assert d["episodes"] == 12 and d["attempts"][-1]["curves"][0]["stage"] == "coarse"
        dist = d["attempts"][-1]["edge_distance"]
        assert set(dist) == set(d["gains"]) and d["edge"] == [g for g, v in dist.items() if v < cells.EDGE_DECADES]
        curves = d["attempts"][-1]["curves"]
        eps = [e for c in curves for e in c["episodes"]]
        assert eps == sorted(eps) and eps[-1] == 12  # the budget, exactly
        best = [b for c in curves for b in c["best"]]
        assert all(b1 <= b0 for b0, b1 in zip(best, best[1:], strict=False))  # best-so-far never rises
    # The better law is chosen on validation scenarios of the training distribution, never on the held-out set.
    objs = {law: cell["laws"][law]["validation_mean"] for law in cells.LAWS}
    assert cell["best_constant_law"] == min(objs, key=objs.get)
    assert all(len(cell["laws"][law]["validation_costs"]) == cells.VALIDATION_EPISODES for law in cells.LAWS)
    assert math.isclose(cell["best_constant"], cell["laws"][cell["best_constant_law"]]["heldout_mean"])
    assert len(cell["scenarios"]) == 2
    assert (cell_dir / "headroom.md").read_text().count("| planar | stationary |") == 1
    assert (cell_dir / "headroom.png").stat().st_size > 1000
    seeds = set(cell["settings"]["training_seeds"])
    assert len(seeds) == 2 and not seeds & set(range(20)) and not seeds & {771177 + i for i in range(20)}


def test_oracles_never_lose_to_their_warm_starts(cell):
    for r in cell["scenarios"]:
        # The constant oracle's first trial is the best constant itself, on the same held-out episode.
        assert math.isclose(r["oracle_curve"]["best"][0], r["best_constant"], rel_tol=1e-9)
        assert r["oracle_constant"] <= r["best_constant"]
        # The schedule oracle's first trial (s = 0, 20 ms agent steps) equals the constant oracle.
        assert math.isclose(r["schedule_curve"]["best"][0], r["oracle_constant"], rel_tol=1e-9)
        assert r["oracle_schedule"] <= r["oracle_constant"]
        assert r["oracle_schedule"] == min(r["schedule_search"], r["oracle_constant"])
    bc = np.mean([r["best_constant"] for r in cell["scenarios"]])
    assert math.isclose(cell["best_constant_first"], bc)
    assert math.isclose(cell["headroom"], (bc - cell["oracle_schedule"]) / bc)
    assert cell["headroom"] >= 0.0


def test_best_constant_is_what_its_gains_give(cell):
    """The chosen gains, as absolute gains with the zero action (how tt-eval --gains runs a gains file)."""
    law = cell["best_constant_law"]
    d = cell["laws"][law]
    hs = load_heldout("planar")
    env = gym.make(hs.env_id, **hs.env_kwargs, controller=law, gains=d["gains"], agent_dt=15.0)
    try:
        for i in range(2):
            cost = run_episode(env, np.zeros(env.action_space.shape, np.float32), i, hs.options(i))
            assert math.isclose(cost, d["heldout_costs"][i], rel_tol=1e-6)
    finally:
        env.close()


def test_floor_is_the_t0_row_plus_the_bias(cell):
    hs = load_heldout("planar")
    env = gym.make(hs.env_id, **hs.env_kwargs)
    base = env.unwrapped
    for r in cell["scenarios"]:
        sc = hs.scenarios[r["index"]]
        bias = base.force_weight * abs(sc["sensor_bias"]) * (base.n_physics - 1) * base.dt_physics / base.force_scale
        # Planar: the start pose is on the trajectory; the force at t = 0 is the penetration force.
        f0 = sc["stiffness"] * max(0.0, -sc["surface_offset"])
        row0 = base.force_weight * base.dt_physics * abs(sc["desired_force"] - f0) / base.force_scale
        assert math.isclose(r["floor_terms"]["sensor_bias"], bias, rel_tol=1e-9)
        assert math.isclose(r["floor_terms"]["t0_row"], row0, rel_tol=1e-6)
        assert math.isclose(r["floor"], bias + row0, rel_tol=1e-9)
        assert r["floor"] < r["best_constant"]
    env.close()
    assert cell["floor"] > 0 and cell["floor_first"] == pytest.approx(np.mean([r["floor"] for r in cell["scenarios"]]))


def test_resume_skips_a_done_cell(cell_dir, monkeypatch, capsys):
    _no_simulation(monkeypatch)
    path = cell_dir / "cells" / "planar-stationary.json"
    before = path.read_bytes()
    assert cli.main(["run", *[a for a in TINY if a != "--quiet"], "--out", str(cell_dir)]) == 0
    assert path.read_bytes() == before
    assert "skipped" in capsys.readouterr().err


def test_report_from_json_alone(cell_dir, tmp_path, monkeypatch):
    _no_simulation(monkeypatch)
    shutil.copy(cell_dir / "headroom.json", tmp_path / "headroom.json")  # no cell files at all
    assert cli.main(["report", "--out", str(tmp_path)]) == 0
    assert "| planar | stationary |" in (tmp_path / "headroom.md").read_text()
    assert (tmp_path / "headroom.png").stat().st_size > 1000
    (tmp_path / "headroom.json").write_text("[{\"robot\": \"planar\"}]")
    assert cli.main(["report", "--out", str(tmp_path)]) == 2


def test_agent_fills_the_map(cell_dir, tmp_path, monkeypatch, capsys):
    out = tmp_path / "m"
    shutil.copytree(cell_dir, out)
    names = [s["name"] for s in load_heldout("planar").scenarios]
    rows = [{"method": "trained", "scenario": n, "cost": 1.0 + 0.1 * i} for i, n in enumerate(names)]
    res = tmp_path / "results.json"
    res.write_text(json.dumps({"rows": rows}))
    _no_simulation(monkeypatch)
    assert cli.main(["agent", "--robot", "planar", "--results", str(res), "--out", str(out)]) == 0
    row = json.loads((out / "headroom.json").read_text())[0]
    assert row["agent"] == pytest.approx(np.mean([r["cost"] for r in rows]))
    assert row["agent_first"] == pytest.approx(1.05)
    assert cli.main(["agent", "--robot", "planar", "--results", str(res), "--method", "tuned", "--out", str(out)]) == 2
    assert "--method='tuned' is not in" in capsys.readouterr().err


@pytest.mark.parametrize("extra, words", [
    (["--robots", "scara"], "robot='scara' is not allowed"),
    (["--families", "wobbly"], "family='wobbly' is not allowed"),
    (["--laws", "pid"], "law='pid' is not allowed"),
    (["--budget", "0"], "--budget=0 must be >= 1"),
    (["--per-trial", "0"], "--per-trial=0 must be >= 1"),
    (["--budget", "1"], "less than one trial"),
    (["--first", "0"], "--first=0 must be >= 1"),
    (["--first", "21"], "--first=21 must be <= 20"),
    (["--schedule-trials", "0"], "--schedule-trials=0 must be >= 1"),
    (["--gain-decades", "0"], "--gain-decades=0.0 must be"),
    (["--coarse-fraction", "1"], "--coarse-fraction=1.0 must be in (0, 1)"),
    (["--env-kwargs", "controller=hybrid"], "set by tt-headroom itself"),
    (["--env-kwargs", "termination_cost_rate=-1"], "termination_cost_rate=-1 must be finite and >= 0"),
    (["--env-kwargs", "gravity_compensation=false"], "gravity_compensation=False needs action_mode='torque'"),
])
def test_bad_inputs_exit_2_before_any_episode(extra, words, tmp_path, monkeypatch, capsys):
    _no_simulation(monkeypatch)
    assert cli.main(["run", *TINY, "--out", str(tmp_path), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tt-headroom: ") and words in err and "\n" not in err


def test_unwritable_out_dir_exits_2(tmp_path, monkeypatch, capsys):
    _no_simulation(monkeypatch)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cli.main(["run", *TINY, "--out", str(blocker / "sub")]) == 2
    assert "is not a writable folder" in capsys.readouterr().err


def test_rescore_reruns_the_recorded_constants_under_the_current_rule(cell_dir, tmp_path):
    """Finished episodes come out as recorded (a different cost is refused: not a rule change); a law
    choice the rule would flip is refused (the oracles were tuned around the old one). The committed
    platform cells are where early ends were recharged (results/headroom/cells/*.json, ``rescored``)."""
    out = tmp_path / "map"
    shutil.copytree(cell_dir, out)
    path = out / "cells" / "planar-stationary.json"
    before = json.loads(path.read_text())
    assert cli.main(["rescore", "--out", str(out)]) == 0
    after = json.loads(path.read_text())
    for law, d in before["laws"].items():
        assert after["laws"][law]["heldout_costs"] == d["heldout_costs"]
        assert after["laws"][law]["validation_costs"] == d["validation_costs"]
    assert after["best_constant"] == before["best_constant"] and after["rescored"]["episodes_rerun"] > 0
    # A finished episode recorded at another cost is refused: that is a different simulation, not a rule.
    doc = json.loads(path.read_text())
    law = doc["best_constant_law"]
    doc["laws"][law]["heldout_costs"][-1] += 1.0
    path.write_text(json.dumps(doc))
    assert cli.main(["rescore", "--out", str(out)]) == 2
    doc["laws"][law]["heldout_costs"][-1] -= 1.0
    path.write_text(json.dumps(doc))
    # The other law made the validation winner on paper: a flip under the current rule is refused.
    doc = json.loads(path.read_text())
    other = next(x for x in doc["laws"] if x != law)
    doc["best_constant_law"] = other
    path.write_text(json.dumps(doc))
    assert cli.main(["rescore", "--out", str(out)]) == 2


# ------------------------------------------------------------------ the search pieces, without the env
def _quadratic(target: np.ndarray):
    def objective(points):
        return [(float(np.sum((np.asarray(p) - target) ** 2)), False) for p in points]

    return objective


def test_cma_run_keeps_the_budget_and_converges():
    state = search.SearchState(per_trial=1)
    target = np.array([0.7, -1.2, 0.3])
    curve = search.cma_run(state, _quadratic(target), np.zeros(3), 0.5, -2.0, 2.0, 203, seed=1, stage="r")
    assert curve.trials == len(state.values) <= 203
    assert state.best_value < 1e-3


def test_latin_hypercube_is_stratified():
    pts = search.latin_hypercube(8, 3, -2.0, 2.0, np.random.default_rng(0))
    assert pts.shape == (8, 3)
    for j in range(3):
        assert sorted(np.floor((pts[:, j] + 2.0) / 0.5).astype(int).tolist()) == list(range(8))


def test_distinct_starts_prefer_stable_and_distant_points():
    st = search.SearchState(per_trial=1)
    for x, v, pen in (([0.0, 0.0], 0.1, True), ([1.0, 1.0], 0.2, False), ([1.1, 1.0], 0.25, False),
                      ([-1.0, 0.5], 0.3, False)):
        st.xs.append(np.array(x))
        st.values.append(v)
        st.penalised.append(pen)
    assert search.distinct_starts(st, 3, 0.5) == [1, 3]


def test_edge_gain_widens_the_box(monkeypatch):
    calls = []

    def fake_search(cell, settings, law, decades, runner, *, quiet, attempt, carry):
        calls.append(decades)
        if len(calls) == 2:  # the widened search starts from the narrower one's best
            assert [list(c) for c in carry] == [[1.95, 0.0]]
        st = search.SearchState(per_trial=1)
        st.xs.append(np.array([decades - 0.05, 0.0]) if len(calls) == 1 else np.array([2.4, 0.0]))
        st.values.append(1.0)
        st.penalised.append(False)
        return st, ["kp", "ki"], {"kp": 1.0, "ki": 1.0}

    monkeypatch.setattr(cells, "search_constant", fake_search)
    settings = cells.HeadroomSettings(budget=1, per_trial=1, gain_decades=2.0, coarse_fraction=0.25, restarts=1,
                                      min_distance=0.5, sigma0=0.5, max_widen=2, widen_step=1.0, first=1,
                                      oracle_trials=1, schedule_trials=1, oracle_sigma=0.3, seed=0, eval_seed=0)
    ls = cells.best_constant_for_law(None, settings, "hybrid", None, quiet=True)
    assert calls == [2.0, 3.0] and ls.gain_decades == 3.0 and ls.edge == []
    assert cells.edge_gains(np.array([1.95, -1.95, 1.0]), ["a", "b", "c"], 2.0) == ["a", "b"]


def test_every_family_has_a_feature():
    assert set(FAMILIES) <= set(episodes.FEATURES)
    for name, spec in episodes.FEATURES.items():
        assert spec.family == name and spec.scale > 0


SCHEDULE_CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs" / "train").glob("*_schedule.yaml"))


@pytest.mark.parametrize("cfg_path", SCHEDULE_CONFIGS, ids=lambda p: p.stem)
def test_schedule_config_zero_action_is_its_cells_best_constant(cfg_path):
    """A scheduling agent's a = 0 is the committed map's best constant (its gains, its law), on the
    same held-out episode: the agent can only add a schedule around the baseline it is compared with.
    Where the map was re-tuned after the config was written (results/headroom/agents/CELL.json says
    so), a = 0 is the centre that evaluation recorded, and the evaluation compared the agent with the
    map's current constant instead."""
    from agents.config import load_config
    from agents.envs import heldout_env_kwargs
    from tt_envs.scenarios import heldout_name, load_heldout

    cfg = load_config(cfg_path)
    robot, family = cfg_path.stem.split("_", 1)[0], cfg_path.stem.split("_", 1)[1].rsplit("_schedule", 1)[0]
    cell = json.loads((Path(__file__).resolve().parents[1] / "results" / "headroom" / "cells" /
                       f"{robot}-{family}.json").read_text())
    law = cell["best_constant_law"]
    evaluation = Path(__file__).resolve().parents[1] / "results" / "headroom" / "agents" / f"{robot}-{family}.json"
    record = json.loads(evaluation.read_text())
    if record.get("centre_is_cell_constant", True):
        assert cfg["env_kwargs"]["controller"] == law
        expected = cell["laws"][law]["heldout_costs"][0]
    else:
        assert record["law"] == law and record["centre_law"] == cfg["env_kwargs"]["controller"]
        expected = record["centre_costs"][0]
    hs = load_heldout(heldout_name(robot, family))
    env = gym.make(cfg["env_id"], **heldout_env_kwargs(cfg["env_id"], cfg["env_kwargs"], hs.env_kwargs))
    env.reset(seed=0, options=hs.options(0))
    total = 0.0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        total += r
        if term or trunc:
            break
    assert -total == pytest.approx(expected, rel=1e-4)
