"""Test-side names for the launch helpers (they live in grasp_run.processes and .probe)."""

from grasp_run.probe import (Latest, NodeNotReady, RosProbe, best_effort_qos,  # noqa: F401
                             latched_qos, wait_ready)
from grasp_run.processes import (REPO_ROOT, NodeProcess, claim_domain_id,  # noqa: F401
                                 group_members, ros_environment, wait_until)
