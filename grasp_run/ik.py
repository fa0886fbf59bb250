"""Damped-least-squares IK of the hand frame on the Pinocchio model, within joint limits."""

import numpy as np
import pinocchio as pin

from grasp_run.params import ExecutorParams
from panda_description import ARM_LIMITS, FINGER_MAX_M, HAND_FRAME, PandaKinematics

MAX_STEP_RAD = 0.4      # cap each Newton step: large steps from far seeds overshoot and wrap
DISTINCT_RAD = 0.05     # solutions closer than this (max abs joint diff) are the same one


class IkSolver:
    """6-D pose IK for the 7 arm joints (fingers held open). One instance per thread."""

    def __init__(self, kin: PandaKinematics, params: ExecutorParams, frame: str = HAND_FRAME):
        self.model = kin.model
        self.data = kin.model.createData()
        self.fid = kin.frame_id(frame)
        self.params = params
        m = params.joint_limit_margin_rad
        self.q_min = ARM_LIMITS.q_min + m
        self.q_max = ARM_LIMITS.q_max - m
        self.rng = np.random.default_rng(params.ik_rng_seed)
        self._q9 = np.full(9, FINGER_MAX_M)

    def _error(self, q: np.ndarray, target: pin.SE3) -> np.ndarray:
        self._q9[:7] = q
        pin.forwardKinematics(self.model, self.data, self._q9)
        current = pin.updateFramePlacement(self.model, self.data, self.fid)
        return pin.log6(current.actInv(target)).vector  # twist in the hand's local frame

    def _jacobian(self) -> np.ndarray:
        pin.computeJointJacobians(self.model, self.data, self._q9)
        return pin.getFrameJacobian(self.model, self.data, self.fid, pin.LOCAL)[:, :7]

    def converged(self, err: np.ndarray) -> bool:
        return (np.linalg.norm(err[:3]) <= self.params.ik_pos_tol_m
                and np.linalg.norm(err[3:]) <= self.params.ik_rot_tol_rad)

    def solve_one(self, T_target: np.ndarray, seed: np.ndarray,
                  max_iter: int | None = None) -> np.ndarray | None:
        """Iterates from seed; the joint vector on convergence within limits, else None."""
        target = pin.SE3(T_target[:3, :3], T_target[:3, 3])
        q = np.clip(np.asarray(seed, dtype=float), self.q_min, self.q_max)
        lam2 = self.params.ik_damping**2
        for _ in range(max_iter or self.params.ik_max_iter):
            err = self._error(q, target)
            if self.converged(err):
                return q
            J = self._jacobian()
            dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(6), err)
            n = np.abs(dq).max()
            if n > MAX_STEP_RAD:
                dq *= MAX_STEP_RAD / n
            # Clamping (not rejecting) lets the iteration slide along a limit it touches.
            q = np.clip(q + dq, self.q_min, self.q_max)
        return q if self.converged(self._error(q, target)) else None

    def random_seeds(self, n: int) -> list[np.ndarray]:
        return [self.rng.uniform(self.q_min, self.q_max) for _ in range(n)]

    def solve(self, T_target: np.ndarray, seeds: list[np.ndarray],
              n_random: int | None = None) -> list[np.ndarray]:
        """Distinct solutions from the given seeds then random ones, closest to seeds[0] first."""
        n_random = self.params.ik_random_seeds if n_random is None else n_random
        solutions: list[np.ndarray] = []
        for seed in list(seeds) + self.random_seeds(n_random):
            q = self.solve_one(T_target, seed)
            if q is not None and all(np.abs(q - s).max() > DISTINCT_RAD for s in solutions):
                solutions.append(q)
        ref = np.asarray(seeds[0]) if len(seeds) else None
        if ref is not None:
            solutions.sort(key=lambda q: float(np.abs(q - ref).sum()))
        return solutions
