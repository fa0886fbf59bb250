"""Shared fixtures of the executor tests: one Planner (URDF + meshes) per session; the
simulator and executor as processes (`stack`)."""


import numpy as np
import pytest

from grasp_harness import scenes
from grasp_run.grasp_pose import GraspCandidateIn
from grasp_run.params import ExecutorParams
from grasp_run.screening import Planner
from tests.support.executor_stack import start_stack


@pytest.fixture(scope="session")
def params() -> ExecutorParams:
    return ExecutorParams()


@pytest.fixture(scope="session")
def planner(params) -> Planner:
    return Planner(params)


@pytest.fixture(scope="session")
def seed_cloud() -> np.ndarray:
    return scenes.seed_scene()


def top_candidate(center_xy, height, closing=(0, 1, 0), depth=0.02, score=1.0, net=0.05):
    t = np.array([center_xy[0], center_xy[1], scenes.TABLE_Z + height])
    return GraspCandidateIn(scenes.top_grasp_R(closing), t, depth, net, score)


@pytest.fixture
def stack(launch):
    return start_stack(launch)
