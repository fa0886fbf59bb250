"""config/graspnet.rviz: valid YAML, fixed frame world, and only topics the stack publishes."""

from pathlib import Path

import yaml

from ros_common import names

RVIZ = Path(__file__).resolve().parents[1] / "config" / "graspnet.rviz"


def test_rviz_config_shows_the_stacks_topics_in_world():
    manager = yaml.safe_load(RVIZ.read_text())["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "world"
    topics = {d["Topic"]["Value"] for d in manager["Displays"] if "Topic" in d}
    topics |= {d["Description Topic"]["Value"] for d in manager["Displays"] if "Description Topic" in d}
    published = {"/" + n.lstrip("/") for n in (names.ROBOT_DESCRIPTION, names.CLOUD, names.GRASP_MARKERS,
                                               names.PLANNED_PATH)}
    assert topics == published
    kinds = {d["Class"].split("/")[-1] for d in manager["Displays"]}
    assert {"RobotModel", "TF", "PointCloud2", "MarkerArray"} <= kinds
