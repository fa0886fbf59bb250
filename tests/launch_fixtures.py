"""Test-side names for the launch helpers (they live in grasp_harness.processes and .probe)."""

from grasp_harness.probe import Latest, NodeNotReady, RosProbe, wait_ready
from grasp_harness.processes import (
           REPO_ROOT,
           NodeProcess,
           claim_domain_id,
           group_members,
           ros_environment,
           wait_log,
           wait_until,
)

__all__ = ["REPO_ROOT", "Latest", "NodeNotReady", "NodeProcess", "RosProbe", "claim_domain_id",
           "group_members", "ros_environment", "wait_log", "wait_ready", "wait_until"]
