"""Rendering, mixed into :class:`~tt_envs.envs.base.TargetTrackEnv`: MuJoCo's renderer with the
env's camera, and the markers drawn over the scene (the desired path, the desired point, the contact
force, the scenario family's features). Reads the step's buffers (``_log``, ``_f_world``, ``_tool_pos``,
``_series``), never writes them: rendering changes no result."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from tt_envs import families


class Rendering:
    """``render`` and ``close`` of the env, and the markers they draw (``render_mode`` is set by the env)."""

    #: Scale of the drawn contact-force arrow (m per N): 10 N is drawn 20 cm long.
    FORCE_ARROW_SCALE = 0.02

    #: World offset of every marker from the point it marks, so that the surface or the robot does
    #: not hide it from the env's camera (e.g. lifted above a planar arm seen from the top).
    marker_offset = np.zeros(3)
    #: -1 draws the contact force as the surface's push on the tool (pointing out of the surface,
    #: toward the robot: visible from a camera on the robot's side); +1 as the tool's push on the
    #: surface (for a camera on the surface's far side).
    force_arrow_sign = -1.0

    def _init_rendering(self, camera: Mapping[str, Any] | None) -> None:
        """Keep the camera; the renderer is made at the first :meth:`render` (most envs never draw)."""
        self._camera = dict(camera or {})
        self._renderer = None

    def _forget_path(self) -> None:
        """Drop the drawn desired path: a new scenario moves it (amplitude, period)."""
        if hasattr(self, "_path_cache"):
            del self._path_cache

    def _task_point(self, x: np.ndarray) -> np.ndarray:
        """World position (plus ``marker_offset``) of the tool point for task pose ``x``."""
        p = np.zeros(3)
        p[: min(3, self.n_task) if self.n_task >= 6 else 2] = x[: 3 if self.n_task >= 6 else 2]
        return p + self.marker_offset

    def _path_points(self, n: int = 60) -> np.ndarray:
        x_d, v_d = np.zeros(self.n_task), np.zeros(self.n_task)
        pts = []
        for t in np.linspace(0.0, self.episode_length, n):
            self.trajectory(float(t), x_d, v_d)
            pts.append(self._task_point(x_d))
        return np.array(pts)

    def _render_markers(self) -> list[dict[str, Any]]:
        """Desired path (small green spheres), the desired point now (large green sphere) and the
        contact force (red arrow from the tool point, ``FORCE_ARROW_SCALE`` m per N, drawn as
        ``force_arrow_sign * F`` so that it points toward the camera's side of the surface)."""
        if not hasattr(self, "_path_cache"):
            self._path_cache = self._path_points()
        sphere, arrow = mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ARROW
        markers = [{"type": sphere, "size": np.full(3, 0.007), "pos": p, "rgba": np.array([0.1, 0.8, 0.2, 0.8])}
                   for p in self._path_cache]
        k = max(self._k - 1, 0)
        markers.append({"type": sphere, "size": np.full(3, 0.016), "pos": self._task_point(self._log["x_des"][k]),
                        "rgba": np.array([0.1, 0.9, 0.2, 1.0])})
        markers += self._feature_markers()
        f = self.force_arrow_sign * self._f_world
        norm = float(np.linalg.norm(f))
        if norm > 1e-9:
            z = f / norm
            helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            xa = np.cross(helper, z)
            xa /= np.linalg.norm(xa)
            mat = np.column_stack([xa, np.cross(z, xa), z])
            pos = self._tool_pos + self.marker_offset
            markers.append({"type": arrow, "size": np.array([0.02, 0.02, self.FORCE_ARROW_SCALE * norm]),
                            "pos": pos, "mat": mat.ravel(), "rgba": np.array([0.9, 0.1, 0.1, 1.0])})
        return markers

    #: Marker colours of the family features along the path (stiffness, friction, groove) and of a burst.
    FEATURE_RGBA = {"stiffness_patches": (0.55, 0.2, 0.8, 0.9), "friction_patches": (0.6, 0.35, 0.1, 0.9),
                    "grooves": (0.3, 0.3, 0.3, 0.9), "force_bursts": (1.0, 0.55, 0.0, 1.0)}

    def _feature_markers(self) -> list[dict[str, Any]]:
        """The scenario's patches and grooves as coloured spheres along the desired path (where the
        tool passes over them), and an acting force burst as an orange arrow at the tool."""
        sc, axis = self.scenario, int(self.trajectory.axis)
        base = np.array(self.trajectory.base, dtype=float)
        out = []
        for key in families.PATH_KEYS:
            rgba = np.array(self.FEATURE_RGBA[key])
            for r in sc.get(key) or ():
                for s in np.linspace(r["start"], r["end"], max(2, min(20, int((r["end"] - r["start"]) / 0.005)))):
                    x = base.copy()
                    x[axis] += s
                    out.append({"type": mujoco.mjtGeom.mjGEOM_SPHERE, "size": np.full(3, 0.011),
                                "pos": self._task_point(x), "rgba": rgba})
        burst = float(self._series[max(self._k - 1, 0), 0]) if self._family_on[1] else 0.0
        if burst != 0.0:
            z = np.sign(burst) * self._dist_dir * self.force_arrow_sign * -1.0
            helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            xa = np.cross(helper, z)
            xa /= np.linalg.norm(xa)
            mat = np.column_stack([xa, np.cross(z, xa), z])
            out.append({"type": mujoco.mjtGeom.mjGEOM_ARROW,
                        "size": np.array([0.015, 0.015, self.FORCE_ARROW_SCALE * abs(burst)]),
                        "pos": self._tool_pos + self.marker_offset, "mat": mat.ravel(),
                        "rgba": np.array(self.FEATURE_RGBA["force_bursts"])})
        return out

    def render(self):
        """``rgb_array``: an (H, W, 3) uint8 frame; ``human``: a window. Both draw the robot, the
        surface, the desired path and the contact force. Headless machines need ``MUJOCO_GL=egl``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(self.model, self.data, default_cam_config=self._camera,
                                            width=640, height=480)
        viewer = self._renderer._get_viewer(self.render_mode)
        for marker in self._render_markers():
            viewer.add_marker(**marker)
        return self._renderer.render(self.render_mode)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
