"""The control laws against hand-built cases and the textbook laws they reduce to."""

import numpy as np
import pytest

from tt_envs.control import HybridControl, TargetTrackingParallel, TargetTrackingSerial, selection_matrix

J = np.array([[2.0, 1.0], [0.0, 1.0]])          # J^-1 = [[0.5, -0.5], [0, 1]]
X_e = np.array([0.1, 0.2])
V_e = np.array([0.0, -0.3])
F_e = np.array([1.5, -2.0])
F_d = np.array([10.0, 4.0])
g = np.array([0.7, -0.2])
DT = 0.01
HC_GAINS = {"kp": 10.0, "ki": 5.0, "kd": 2.0, "c1": 0.3, "c2": 0.4}
TT_GAINS = {"kp": 3.0, "ki": 2.0, "kd": 0.5, "c1": 20.0, "c2": 4.0}


def test_hybrid_all_position_is_joint_space_pid_by_hand():
    law = HybridControl([1, 1], HC_GAINS)
    tau = law(J, X_e, V_e, F_e, F_d, g, DT)
    # J^-1 X_e = [-0.05, 0.2], J^-1 V_e = [0.15, -0.3], integral = DT * J^-1 X_e
    expected = g + 10 * np.array([-0.05, 0.2]) + 2 * np.array([0.15, -0.3]) + 5 * DT * np.array([-0.05, 0.2])
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tau - g, [-0.2025, 1.41], atol=1e-12)


def test_hybrid_all_force_is_jacobian_transpose_force_pi():
    law = HybridControl([0, 0], HC_GAINS)
    tau = law(J, X_e, V_e, F_e, F_d, g, DT)
    expected = g + J.T @ F_d + 10 * 0.3 * J.T @ F_e + 5 * 0.4 * DT * J.T @ F_e
    np.testing.assert_allclose(tau, expected, atol=1e-12)


def test_hybrid_mixed_selection_matches_dense_formula_over_steps():
    delta = [0, 1]
    S = selection_matrix(delta)
    eye = np.eye(2)
    law = HybridControl(delta, HC_GAINS)
    Jinv = np.linalg.inv(J)
    integral = np.zeros(2)
    rng = np.random.default_rng(1)
    for _ in range(5):
        xe, ve, fe = rng.normal(size=(3, 2))
        integral += (Jinv @ S @ xe + 0.4 * J.T @ (eye - S) @ fe) * DT
        expected = (g + J.T @ (eye - S) @ F_d + 10 * (Jinv @ S @ xe + 0.3 * J.T @ (eye - S) @ fe)
                    + 2 * Jinv @ S @ ve + 5 * integral)
        np.testing.assert_allclose(law(J, xe, ve, fe, F_d, g, DT), expected, atol=1e-12)


def test_target_tracking_all_position_is_jacobian_transpose_pd():
    law = TargetTrackingSerial([1, 1], TT_GAINS)
    tau = law(J, X_e, V_e, F_e, F_d, g, DT)
    np.testing.assert_allclose(tau, g + J.T @ (20 * X_e + 4 * V_e), atol=1e-12)


def test_target_tracking_all_force_by_hand_with_derivative():
    law = TargetTrackingSerial([0, 0], TT_GAINS)
    tau1 = law(J, X_e, V_e, F_e, F_d, g, DT)
    np.testing.assert_allclose(tau1, g + J.T @ (F_d + 3 * F_e + 2 * DT * F_e), atol=1e-12)
    F_e2 = np.array([1.0, -1.0])
    tau2 = law(J, X_e, V_e, F_e2, F_d, g, DT)
    dFe = (F_e2 - F_e) / DT
    np.testing.assert_allclose(tau2, g + J.T @ (F_d + 3 * F_e2 + 2 * DT * (F_e + F_e2) + 0.5 * dFe), atol=1e-10)


def test_target_tracking_uses_no_inverse_and_axis_weights_scale_virtual_spring():
    law = TargetTrackingSerial([1, 1], TT_GAINS, axis_weights=[1.0, 0.1])
    tau = law(J, X_e, V_e, F_e, F_d, g, DT)
    np.testing.assert_allclose(tau, g + J.T @ (np.array([1.0, 0.1]) * (20 * X_e + 4 * V_e)), atol=1e-12)
    singular = np.array([[1.0, 1.0], [1.0, 1.0]])
    assert np.isfinite(law(singular, X_e, V_e, F_e, F_d, g, DT)).all()


def test_target_tracking_parallel_by_hand():
    Jinv = np.array([[1.0, 0.5], [-0.5, 2.0]])
    gains = {"kp": 100.0, "ki": 1.0, "kd": 10.0, "c_f": 0.05}
    law = TargetTrackingParallel([1, 0], gains)
    tau = law(Jinv, X_e, V_e, F_e, F_d, np.zeros(2), DT)
    u = Jinv @ np.array([X_e[0], 0.05 * F_e[1]])
    ud = Jinv @ np.array([V_e[0], 0.0])
    np.testing.assert_allclose(tau, 100 * u + 10 * ud + 1 * DT * u, atol=1e-12)


def test_reset_clears_integrator_and_windup_clamps():
    law = HybridControl([1, 1], HC_GAINS, windup_limit=0.5)
    for _ in range(1000):
        law(J, X_e, V_e, F_e, F_d, g, DT)
    # |Ki * integral| never exceeds the limit
    assert np.all(np.abs(law.ki * law.state.integral) <= 0.5 + 1e-12)
    law.reset()
    tau = law(J, X_e, V_e, F_e, F_d, g, DT)
    np.testing.assert_allclose(tau, HybridControl([1, 1], HC_GAINS)(J, X_e, V_e, F_e, F_d, g, DT))


def test_hybrid_singular_jacobian_does_not_raise():
    law = HybridControl([1, 1], HC_GAINS)
    tau = law(np.array([[1.0, 2.0], [2.0, 4.0]]), X_e, V_e, F_e, F_d, g, DT)
    assert np.isfinite(tau).all()


@pytest.mark.parametrize("gains, match", [
    ({**HC_GAINS, "kp": -1.0}, "kp=-1.0"),
    ({**HC_GAINS, "kd": float("nan")}, "kd=nan"),
    ({**HC_GAINS, "zeta": 1.0}, "zeta"),
    ({"kp": 1.0}, "needs gains"),
])
def test_bad_gains_raise_naming_the_value(gains, match):
    with pytest.raises(ValueError, match=match):
        HybridControl([0, 1], gains)


def test_negative_c_f_is_rejected_with_the_sign_convention_hint():
    with pytest.raises(ValueError, match="c_f"):
        TargetTrackingParallel([1, 0], {"kp": 1.0, "ki": 1.0, "kd": 1.0, "c_f": -0.05})


def test_selection_mask_must_be_binary():
    with pytest.raises(ValueError, match="0 \\(force\\) or 1"):
        HybridControl([0, 0.5], HC_GAINS)
    np.testing.assert_array_equal(selection_matrix([0, 1, 1]), np.diag([0.0, 1.0, 1.0]))
