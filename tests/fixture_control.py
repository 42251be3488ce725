"""A plain Cartesian impedance controller used as a test fixture for the simulator.

It realises K_m (6x6, tool frame) and a critically damping B_x (from M_x at the start
posture) through the drive servo
(K_q = J^T K_m J, D_q = J^T B_x J, plus a null-space posture term) and presses with F_d by
feedforward, tau_ff = J^T F_d. It is deliberately simpler than `spacepeg.control`.
"""

from __future__ import annotations

import numpy as np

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


class FixtureImpedance:
    def __init__(self, arm, Km, k_null=50.0, d_null=5.0):
        self.arm, self.Km, self.k_null, self.d_null = arm, Km, k_null, d_null

    def reset(self, q0):
        self.q0 = np.array(q0, float)
        self.q_ref = self.q0.copy()
        # the tool moves a few centimetres: B_x from M_x at the start posture serves the run
        inertia = self.arm.operational_space(self.q0, np.zeros(self.arm.n)).inertia
        self.Bx = critical_damping(inertia, self.Km)

    def __call__(self, obs):
        arm, ref = self.arm, obs.reference
        for _ in range(1):  # one Newton step: the reference moves < 1 mm per control period
            e = pose_error(arm.tool_pose(self.q_ref), ref.pose)
            Jr = arm.jacobian(self.q_ref)
            Jp = right_pinv(Jr)
            null = np.eye(arm.n) - Jp @ Jr
            self.q_ref = self.q_ref + Jp @ e + null @ (0.2 * (self.q0 - self.q_ref))
        J = arm.jacobian(obs.q)
        Jp = right_pinv(J)
        P = np.eye(arm.n) - Jp @ J
        K = J.T @ self.Km @ J + self.k_null * P
        D = J.T @ self.Bx @ J + self.d_null * P
        tau = J.T @ ref.force
        return JointCommand(
            tau,
            self.q_ref.copy(),
            Jp @ ref.twist,
            0.5 * (K + K.T),
            0.5 * (D + D.T),
            {"force_z": float(-obs.wrench[2])},
        )
