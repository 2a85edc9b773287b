"""A rendered frame of every env shows the robot, the surface, the desired path and the contact force.

Rendering needs an OpenGL context; headless that is EGL, chosen when mujoco is first imported, so the
frames are made in a fresh process with MUJOCO_GL=egl. Skipped, with the reason, where no GL works.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import tt_envs

SCRIPT = r"""
import json, sys
import numpy as np, gymnasium as gym, imageio.v2 as imageio
import tt_envs
out = {}
for env_id in tt_envs.ENV_IDS:
    env = gym.make(env_id, render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    for _ in range(60):
        env.step(np.zeros(env.action_space.shape))
    frame = env.render()
    imageio.imwrite(f"{sys.argv[1]}/{env_id}.png", frame)
    np.save(f"{sys.argv[1]}/{env_id}.npy", frame)
    out[env_id] = list(frame.shape)
    env.close()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    folder = tmp_path_factory.mktemp("frames")
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(folder)], capture_output=True, text=True, env=env,
                          timeout=300)
    if proc.returncode != 0:
        if any(s in proc.stderr for s in ("EGL", "OpenGL", "GLFW", "gladLoadGL", "libGL")):
            pytest.skip(f"no OpenGL context for MuJoCo here (MUJOCO_GL={env['MUJOCO_GL']}): "
                        f"{proc.stderr.strip().splitlines()[-1]}")
        raise AssertionError(proc.stderr)
    shapes = json.loads(proc.stdout.strip().splitlines()[-1])
    return {env_id: np.load(folder / f"{env_id}.npy") for env_id in shapes}


@pytest.mark.parametrize("env_id", list(tt_envs.ENV_IDS))
def test_frame_shows_robot_surface_path_and_force(frames, env_id):
    img = frames[env_id].astype(int)
    assert img.shape == (480, 640, 3)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert (img.sum(axis=2) > 60).mean() > 0.02, "frame is (nearly) black"
    assert ((b > r + 40) & (b > 120)).sum() > 200 or ((r > 150) & (g > 80) & (b < 90)).sum() > 200, "no robot"
    assert ((r > 180) & (g < 80) & (b < 80)).sum() > 20, "no red force arrow"
    assert ((g > r + 60) & (g > b + 60)).sum() > 5, "no green desired path / desired point"
