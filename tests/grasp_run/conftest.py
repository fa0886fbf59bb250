"""Shared fixtures of the executor tests: one Planner (URDF + meshes) per session; the
simulator and executor as processes (`stack`)."""


import numpy as np
import pytest

from grasp_harness import scenes
from grasp_run.grasp_pose import GraspCandidateIn
from grasp_run.params import ExecutorParams
from grasp_run.screening import Planner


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
    launch("panda_sim", ["-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                         "config/sim_params.yaml", "-p", "real_time_factor:=0.0"],
           ready_topic="/joint_states", ready_service="/sim/reset")
    # The flat-out sim publishes clouds many times faster than real time, so the executor
    # keeps more of them: a test's seconds between its cloud and its trigger must not evict it.
    return launch("grasp_run_executor", ["-m", "grasp_run.executor_node", "--ros-args",
                                         "--params-file", "config/grasp_run_params.yaml",
                                         "-p", "cloud_buffer_size:=100", "-p", "use_sim_time:=true"],
                  ready_service="/grasp_run/start", timeout_s=90.0)
