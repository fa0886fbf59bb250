"""The QoS profiles of the stack's topics, defined once so publishers and readers match."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def latched() -> QoSProfile:
    """Reliable, transient-local, depth 1: a late subscriber still gets the last message
    (/best_grasp, /sim/objects)."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def reliable(depth: int = 1) -> QoSProfile:
    """Reliable, volatile. At depth 1 a publisher with it reaches both best-effort
    (sensor-data) and reliable readers (the camera's clouds)."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def best_effort(depth: int = 10) -> QoSProfile:
    """Best-effort, volatile: what a sensor-data reader asks for."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)
