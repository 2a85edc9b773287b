"""A new shared keyword that the step reads takes three places (docs/design.md, *Where a change goes*):
its declaration with check and docs (``envs/options.py``), its ``StepConfig`` field (``engine/records.py``)
and its use in the step. This module makes exactly those three edits in a copy of the package, a toy
``step_charge`` (a cost charged every agent step), and runs the copy in a fresh process: the keyword is
accepted, checked, documented, pickled, and both loops charge it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "tt_envs"

#: The three edits: (file, the text it must hold once, what replaces it).
EDITS = [
    ("envs/options.py", '    inner_loop: str = _opt(',
     '    step_charge: float = _opt(0.0, "cost charged every agent step", check=Number(zero=True))\n'
     '    inner_loop: str = _opt('),
    ("engine/records.py", "    max_pose_error: float\n", "    max_pose_error: float\n    step_charge: float\n"),
    ("engine/parts.py", "    out.reward[0] = r_pos + r_force - penalty - remaining\n",
     "    out.reward[0] = r_pos + r_force - penalty - remaining - cfg.step_charge\n"),
]

SCRIPT = textwrap.dedent('''
    import pickle
    import gymnasium as gym
    import numpy as np
    import tt_envs
    from tt_envs.robots.planar.env import PlanarWallEnv

    assert tt_envs.__file__.startswith({root!r}), tt_envs.__file__
    for loop in ("python", "compiled"):
        rewards = {{}}
        for charge in (0.0, 0.25):
            env = gym.make("TargetTrack-Planar-v0", step_charge=charge, inner_loop=loop, episode_length=0.2)
            env.reset(seed=0)
            zero = np.zeros(env.action_space.shape, dtype=np.float32)
            rewards[charge] = np.array([env.step(zero)[1] for _ in range(10)])
        np.testing.assert_allclose(rewards[0.25] - rewards[0.0], -0.25, rtol=0, atol=1e-12)
    assert "| step_charge | 0.0 | cost charged every agent step |" in PlanarWallEnv.__doc__
    assert PlanarWallEnv.keywords()["step_charge"] == 0.0
    try:
        gym.make("TargetTrack-Planar-v0", step_charge=-1.0)
    except ValueError as e:
        assert "step_charge=-1.0 must be finite and >= 0" in str(e), e
    else:
        raise AssertionError("a negative step_charge was accepted")
    env = pickle.loads(pickle.dumps(PlanarWallEnv(step_charge=0.5)))
    assert env.options.step_charge == 0.5
    print("three edits: ok")
''')


def test_a_new_step_keyword_is_three_edits(tmp_path):
    copy = tmp_path / "tt_envs"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    for rel, old, new in EDITS:
        path = copy / rel
        text = path.read_text()
        assert text.count(old) == 1, f"{rel}: the edit's anchor {old!r} must occur once"
        path.write_text(text.replace(old, new))
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    done = subprocess.run([sys.executable, "-c", SCRIPT.format(root=str(copy))], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "three edits: ok" in done.stdout
