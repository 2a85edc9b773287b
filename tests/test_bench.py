"""tt-bench --quick runs and reports what it promises (figures are not asserted: machines are noisy)."""

import json

from baselines.bench import main


def test_bench_quick_writes_ratios_and_scaling_plot(tmp_path):
    assert main(["--quick", "--envs", "TargetTrack-Planar-v0", "--out", str(tmp_path), "--no-async"]) == 0
    data = json.loads((tmp_path / "bench.json").read_text())
    r = data["envs"]["TargetTrack-Planar-v0"]
    for c in ("hybrid", "target_tracking"):
        assert r["inner_us"][c] > 0 and r["ratio"][c] == r["raw_us"] / r["inner_us"][c]
        assert r["env_step_per_s"][c] > 0 and r["law_us"][c] > 0
    assert data["law_scaling"]["n"] == [3.0, 6.0, 12.0]
    assert (tmp_path / "law_scaling.png").read_bytes()[:4] == b"\x89PNG"
    assert "| TargetTrack-Planar-v0 |" in (tmp_path / "bench.md").read_text()


def test_bench_rejects_unknown_env(tmp_path, capsys):
    assert main(["--quick", "--envs", "Nope-v0", "--out", str(tmp_path)]) == 2
    assert "unknown env id(s) ['Nope-v0']" in capsys.readouterr().err
