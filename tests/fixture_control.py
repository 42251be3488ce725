"""A plain Cartesian impedance controller used as a test fixture for the simulator.

It realises K_m (6x6, tool frame) and a critically damping B_x (from M_x at the start
posture) through the drive servo
(K_q = J^T K_m J, D_q = J^T B_x J, plus a null-space posture term) and presses with F_d by
feedforward, tau_ff = J^T F_d. It is deliberately simpler than `spacepeg.control`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from spacepeg._kernels import _dense_matmul as _mm
from spacepeg._kernels import _dense_matvec as _mv
from spacepeg._kernels import _dense_symmetrised as _sym
from spacepeg._kernels import right_pinv as _right_pinv
from spacepeg._kernels import rotation_log
from spacepeg.servo import JointCommand, pose_error


def critical_damping(Mx: np.ndarray, Km: np.ndarray) -> np.ndarray:
    """B = 2 M^1/2 sqrtm(M^-1/2 K M^-1/2) M^1/2: unit damping ratio in every mode."""
    w, V = np.linalg.eigh(Mx)
    half, inv_half = V @ np.diag(np.sqrt(w)) @ V.T, V @ np.diag(1 / np.sqrt(w)) @ V.T
    lam, U = np.linalg.eigh(inv_half @ Km @ inv_half)
    return 2 * half @ (U @ np.diag(np.sqrt(np.maximum(lam, 0))) @ U.T) @ half


def right_pinv(J: np.ndarray) -> np.ndarray:
    """J^+ = J^T (J J^T)^-1 of a full-row-rank J (the fixture stays away from singularities)."""
    return np.linalg.solve(J @ J.T, J).T


def fixture_terms(R, p, Rd, pd, Jr, q_ref, q0, J, Km, Bx, gains, force, twist):
    """The fixture's algebra in numpy, the reference of the compiled `_fixture_terms`.

    One Newton step of the reference IK at q_ref (tool at (R, p), Jacobian Jr there; the
    plan's pose (Rd, pd)) with a null-space pull to q0, then the servo terms at the measured
    posture (Jacobian J): (q_ref+, tau_ff = J^T F_d, v_ref = J^+ twist, K = J^T Km J +
    k_null P, D = J^T Bx J + d_null P), K and D symmetrised; gains = (k_null, d_null).
    """
    n = J.shape[1]
    e = pose_error(pin.SE3(R, p), pin.SE3(Rd, pd))
    Jp = right_pinv(Jr)
    q_ref = q_ref + Jp @ e + (np.eye(n) - Jp @ Jr) @ (0.2 * (q0 - q_ref))
    Jp = right_pinv(J)
    P = np.eye(n) - Jp @ J
    K = J.T @ Km @ J + gains[0] * P
    D = J.T @ Bx @ J + gains[1] * P
    return q_ref, J.T @ force, Jp @ twist, 0.5 * (K + K.T), 0.5 * (D + D.T)


@njit(cache=True)
def _fixture_terms(R, p, Rd, pd, Jr, q_ref, q0, J, Km, Bx, gains, force, twist):
    """`fixture_terms` compiled: loops instead of BLAS, the rotation log of `_kernels`."""
    n = J.shape[1]
    e = np.empty(6)
    e[:3] = _mv(R.T, pd - p)
    e[3:] = rotation_log(_mm(R.T, Rd))
    Jp = _right_pinv(Jr)
    pull = 0.2 * (q0 - q_ref)
    out_q = q_ref + _mv(Jp, e) + pull - _mv(Jp, _mv(Jr, pull))
    Jp = _right_pinv(J)
    P = -_mm(Jp, J)
    for i in range(n):
        P[i, i] += 1.0
    JT = J.T
    K = _mm(JT, _mm(Km, J))
    D = _mm(JT, _mm(Bx, J))
    for i in range(n):
        for j in range(n):
            K[i, j] += gains[0] * P[i, j]
            D[i, j] += gains[1] * P[i, j]
    return out_q, _mv(JT, force), _mv(Jp, twist), _sym(K), _sym(D)


class FixtureImpedance:
    """The fixture: `right_pinv` is the readable reference of the compiled `_kernels.right_pinv`
    the call uses (tests/test_control.py compares them), and Pinocchio is called without
    `Arm`'s input checks (the loop hands over checked, finite joint vectors)."""

    def __init__(self, arm, Km, k_null=50.0, d_null=5.0):
        self.arm, self.Km, self.k_null, self.d_null = arm, Km, k_null, d_null
        self._data = arm.model.createData()
        self._gains = np.array([k_null, d_null], float)

    def _pose_jacobian(self, q):
        """(tool placement, tool-frame Jacobian (6, n)) at q [rad]."""
        model, data, tool = self.arm.model, self._data, self.arm.tool_id
        pin.computeJointJacobians(model, data, q)  # one kinematic pass: placements and J
        pose = pin.updateFramePlacement(model, data, tool)
        return pose, pin.getFrameJacobian(model, data, tool, pin.LOCAL)

    def reset(self, q0):
        self.q0 = np.array(q0, float)
        self.q_ref = self.q0.copy()
        # the tool moves a few centimetres: B_x from M_x at the start posture serves the run
        inertia = self.arm.operational_space(self.q0, np.zeros(self.arm.n)).inertia
        self.Bx = critical_damping(inertia, self.Km)

    def __call__(self, obs):
        ref = obs.reference
        # one Newton step: the reference moves < 1 mm per control period
        pose, Jr = self._pose_jacobian(self.q_ref)
        R, p = pose.rotation, pose.translation
        Jr = Jr.copy()  # the next kinematic pass reuses Pinocchio's buffers
        _, J = self._pose_jacobian(obs.q)
        target = ref.pose
        self.q_ref, tau, v_ref, K, D = _fixture_terms(
            R, p, target.rotation, target.translation, Jr, self.q_ref, self.q0, J, self.Km,
            self.Bx, self._gains, ref.force, ref.twist,
        )  # fmt: skip
        return JointCommand(tau, self.q_ref.copy(), v_ref, K, D,
                            {"force_z": float(-obs.wrench[2])})  # fmt: skip
