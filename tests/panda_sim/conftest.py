"""Helpers for the sim tests: a damped-least-squares IK on panda_description (tests only)."""

import numpy as np
import pytest

from panda_description import ARM_LIMITS, PandaKinematics


def dls_ik(kin: PandaKinematics, T_goal: np.ndarray, q0: np.ndarray, iters: int = 200,
           damping: float = 1e-3, tol: float = 1e-6) -> np.ndarray:
    """Hand pose T_goal (4x4, world) -> 7 joint angles, from q0; position and orientation."""
    q = np.asarray(q0, float).copy()
    for _ in range(iters):
        T = kin.fk(q)
        e_p = T_goal[:3, 3] - T[:3, 3]
        R_err = T_goal[:3, :3] @ T[:3, :3].T
        w = 0.5 * np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0], R_err[1, 0] - R_err[0, 1]])
        e = np.concatenate([e_p, w])
        if np.linalg.norm(e) < tol:
            break
        J = kin.jacobian(q)
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), e)
        q = ARM_LIMITS.clip(q + dq)
    return q


@pytest.fixture(scope="session")
def kin():
    return PandaKinematics()


@pytest.fixture(scope="session")
def ik(kin):
    return lambda T_goal, q0: dls_ik(kin, T_goal, q0)
