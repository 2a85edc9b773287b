"""Trajectories and disturbances: closed forms, continuity and rates by finite differences."""

import math

import numpy as np
import pytest

from tt_envs.tasks import AxisTrajectory, ConstantSpeedStroke, Sinusoid, SinusoidalForce


def test_paper_sinusoid_starts_and_ends_at_rest_and_holds():
    s = Sinusoid(amplitude=0.2, omega=math.pi / 4, phase=-math.pi / 2, hold_after=12.0)
    assert s(0.0) == pytest.approx((0.0, 0.0), abs=1e-15)
    p12, v12 = s(12.0)
    assert p12 == pytest.approx(0.4) and v12 == pytest.approx(0.0, abs=1e-12)
    assert s(14.0) == (pytest.approx(0.4), 0.0)
    for t in np.linspace(0.1, 11.9, 17):
        h = 1e-6
        assert s(t)[1] == pytest.approx((s(t + h)[0] - s(t - h)[0]) / (2 * h), rel=1e-6, abs=1e-9)


def test_stroke_has_constant_speed_and_turns_at_the_ends():
    s = ConstantSpeedStroke(speed=0.4, travel=0.4)
    assert s.period == pytest.approx(2.0)
    assert s(0.5) == (pytest.approx(0.2), 0.4) and s(1.5) == (pytest.approx(0.2), -0.4)
    ts = np.linspace(0, 6, 6001)
    p = np.array([s(t)[0] for t in ts])
    assert p.min() >= -1e-12 and p.max() <= 0.4 + 1e-12
    assert np.all(np.abs(np.diff(p)) <= 0.4 * 1e-3 + 1e-12)  # continuous, never faster than 0.4 m/s


def test_axis_trajectory_writes_buffers():
    traj = AxisTrajectory(np.array([0.8, -0.2, 0.3]), axis=1, profile=Sinusoid(hold_after=12.0))
    x, v = np.zeros(3), np.zeros(3)
    traj(4.0, x, v)
    np.testing.assert_allclose(x, [0.8, 0.2, 0.3])
    assert v[0] == 0 and v[2] == 0
    with pytest.raises(ValueError, match="axis"):
        AxisTrajectory(np.zeros(3), axis=3, profile=Sinusoid())


def test_sinusoidal_force():
    d = SinusoidalForce(amplitude=5.0, frequency=1.0, direction=(2.0, 0.0, 0.0))
    out = np.zeros(3)
    d(0.25, out)
    np.testing.assert_allclose(out, [5.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="disturbance_amplitude"):
        SinusoidalForce(amplitude=-1.0)


@pytest.mark.parametrize("kwargs, match", [({"omega": 0.0}, "omega"), ({"amplitude": float("nan")}, "amplitude")])
def test_bad_trajectory_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Sinusoid(**kwargs)
