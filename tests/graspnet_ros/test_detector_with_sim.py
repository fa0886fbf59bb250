"""The detector on the real panda_sim: the pick_place table seen from the observation pose.

Both run as real processes. The detector runs with `allow_random_weights:=true` and
`num_point:=2048` to keep CPU time low — random weights still exercise the whole path
(the sim's cloud, FK of the sim's joint state at the cloud's stamp, crop in world, network,
collision filter, NMS, top-K, world poses); only the grasps mean nothing, so the test
checks structure and frames, not grasp quality. The sim runs in real time
(real_time_factor 1) so it does not take a whole core; the detector uses sim time, as in
the demo.
"""

import threading

import pytest

from ros_common.qos import best_effort, latched
from tests.graspnet_ros.best_grasp_checks import assert_well_formed

pytestmark = pytest.mark.ros



def test_best_grasp_from_the_simulated_camera(launch, ros):
    from grasp_interfaces.msg import BestGrasp
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import Marker, MarkerArray

    launch("panda_sim", ["-m", "panda_sim.sim_node", "--ros-args", "--params-file",
                         "config/sim_params.yaml", "-p", "real_time_factor:=1.0"],
           ready_topic="/joint_states", ready_service="/sim/reset")
    cloud_stamps: set[tuple[int, int]] = set()
    lock = threading.Lock()

    def on_cloud(msg):
        with lock:
            cloud_stamps.add((msg.header.stamp.sec, msg.header.stamp.nanosec))

    sub = ros.node.create_subscription(PointCloud2, "/camera/depth/points", on_cloud,
                                       best_effort(1))
    best = ros.latest(BestGrasp, "/best_grasp", latched())
    markers = ros.latest(MarkerArray, "/grasp_poses", best_effort())
    try:
        launch("detector", ["-m", "graspnet_ros.detector_node", "--ros-args", "--params-file",
                            "config/graspnet_params.yaml", "-p", "use_sim_time:=true",
                            "-p", "allow_random_weights:=true", "-p", "num_point:=2048",
                            "-p", "device:=cpu"],
               ready_topic="/best_grasp", timeout_s=120)
        msg = best.wait(150)
        stamp = (msg.pose.header.stamp.sec, msg.pose.header.stamp.nanosec)
        with lock:
            assert stamp in cloud_stamps, "the BestGrasp stamp is not one of the sim's clouds"
        assert_well_formed(msg)
        arr = markers.wait(60, predicate=lambda m: m.markers and (
            m.markers[0].header.stamp.sec, m.markers[0].header.stamp.nanosec) == stamp)
        assert arr.markers[0].action == Marker.DELETEALL
        assert len(arr.markers) == 1 + 2 * len(msg.candidates)
    finally:
        ros.node.destroy_subscription(sub)
        ros.node.destroy_subscription(best.subscription)
        ros.node.destroy_subscription(markers.subscription)
