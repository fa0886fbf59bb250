"""Tiny nodes for the foundation tests: a BestGrasp talker, a relay, a Trigger server.

Topics live under /peer/ so that no other test's latched /best_grasp can reach them.
    python tests/support/best_grasp_peer.py talker    # latches make_best_grasp() on /peer/best_grasp
    python tests/support/best_grasp_peer.py relay     # /peer/best_grasp -> /peer/best_grasp_echo
    python tests/support/best_grasp_peer.py trigger   # serves /test/trigger (std_srvs/Trigger)
    python tests/support/best_grasp_peer.py spawner   # forks a child that sleeps, then spins
"""

import math
import subprocess
import sys

import rclpy
from geometry_msgs.msg import Pose
from grasp_interfaces.msg import BestGrasp, GraspCandidate
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def make_best_grasp(n: int = 10) -> BestGrasp:
    """A BestGrasp whose every field differs per candidate, to catch any lost value."""
    msg = BestGrasp()
    msg.pose.header.frame_id = "world"
    msg.pose.header.stamp.sec = 1234
    msg.pose.header.stamp.nanosec = 567_890_000
    for i in range(n):
        c = GraspCandidate()
        c.pose = Pose()
        c.pose.position.x = 0.3 + 0.01 * i
        c.pose.position.y = -0.1 + 0.02 * i
        c.pose.position.z = 0.22 + 0.001 * i
        half = 0.05 * i
        c.pose.orientation.x = math.sin(half)
        c.pose.orientation.w = math.cos(half)
        c.width = 0.02 + 0.003 * i
        c.depth = 0.01 * (1 + i % 4)
        c.score = 1.5 - 0.1 * i
        msg.candidates.append(c)
    top = msg.candidates[0]
    msg.pose.pose = top.pose
    msg.width, msg.depth, msg.score = top.width, top.depth, top.score
    return msg


def main() -> int:
    mode = sys.argv[1]
    rclpy.init(args=sys.argv)
    node = Node(f"peer_{mode}")
    if mode == "talker":
        pub = node.create_publisher(BestGrasp, "/peer/best_grasp", LATCHED)
        pub.publish(make_best_grasp())
    elif mode == "relay":
        pub = node.create_publisher(BestGrasp, "/peer/best_grasp_echo", LATCHED)
        node.create_subscription(BestGrasp, "/peer/best_grasp", pub.publish, LATCHED)
    elif mode == "trigger":
        def answer(_req, resp):
            resp.success, resp.message = True, "triggered"
            return resp
        node.create_service(Trigger, "/test/trigger", answer)
    elif mode == "spawner":
        # A grandchild in the same process group: teardown must take it down too.
        subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        node.create_publisher(BestGrasp, "/spawner_alive", 1)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
