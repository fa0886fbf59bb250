"""Damped-least-squares IK: converges to FK-generated poses within the joint limits."""

import numpy as np

from grasp_run.ik import IkSolver
from panda_description import ARM_LIMITS


def test_reaches_fk_poses_within_limits(planner, params):
    kin, ik = planner.kin, IkSolver(planner.kin, params)
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(20):
        q_true = rng.uniform(ARM_LIMITS.q_min + 0.2, ARM_LIMITS.q_max - 0.2)
        T = kin.fk(q_true)
        sols = ik.solve(T, [kin.config.observation_q], n_random=3)
        for q in sols:
            Tq = kin.fk(q)
            assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) <= 2 * params.ik_pos_tol_m
            assert np.allclose(Tq[:3, :3], T[:3, :3], atol=5e-3)
            assert ARM_LIMITS.within(q)
        solved += bool(sols)
    assert solved >= 18


def test_solutions_sorted_and_distinct(planner, params):
    kin, ik = planner.kin, IkSolver(planner.kin, params)
    T = kin.fk(kin.config.observation_q)
    T[:3, 3] += [0.1, 0.05, -0.15]
    sols = ik.solve(T, [kin.config.observation_q], n_random=6)
    assert len(sols) >= 2
    d = [np.abs(q - kin.config.observation_q).sum() for q in sols]
    assert d == sorted(d)
    for i in range(len(sols)):
        for j in range(i + 1, len(sols)):
            assert np.abs(sols[i] - sols[j]).max() > 0.05


def test_unreachable_pose_returns_nothing(planner, params):
    ik = IkSolver(planner.kin, params)
    T = np.eye(4)
    T[:3, 3] = [1.5, 0.0, 0.4]
    assert ik.solve(T, [planner.kin.config.observation_q], n_random=2) == []
