"""tt-bench --quick runs and reports what it promises (figures are not asserted: machines are noisy)."""

import json

import tt_envs
from baselines.bench import main


def test_bench_quick_writes_ratios_and_scaling_plot(tmp_path):
    assert main(["--quick", "--out", str(tmp_path), "--no-async"]) == 0
    data = json.loads((tmp_path / "bench.json").read_text())
    md = (tmp_path / "bench.md").read_text()
    for env_id in tt_envs.ENV_IDS:
        r = data["envs"][env_id]
        for c in ("hybrid", "target_tracking"):
            assert r["inner_us"][c] > 0 and r["ratio"][c] == r["raw_us"] / r["inner_us"][c]
            assert r["env_step_per_s"][c] > 0 and r["law_us"][c] > 0
        assert f"| {env_id} |" in md
    scaling = data["law_scaling"]
    assert scaling["n"] == [3.0, 6.0, 12.0]
    assert all(len(scaling[k]) == 3 for k in ("hybrid", "target_tracking", "hybrid_python_call"))
    assert (tmp_path / "law_scaling.png").read_bytes()[:4] == b"\x89PNG"


def test_bench_async_vector_env(tmp_path):
    assert main(["--quick", "--envs", "TargetTrack-Planar-v0", "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "bench.json").read_text())["envs"]["TargetTrack-Planar-v0"]["async_steps_per_s"] > 0


def test_bench_rejects_unknown_env(tmp_path, capsys):
    assert main(["--quick", "--envs", "Nope-v0", "--out", str(tmp_path)]) == 2
    assert "unknown env id(s) ['Nope-v0']" in capsys.readouterr().err
