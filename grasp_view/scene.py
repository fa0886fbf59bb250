"""What the browser view draws, on a viser server: robot, cloud, grippers, hand path, status."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import viser
import yourdfpy
from matplotlib import colormaps
from viser.extras import ViserUrdf

from grasp_view.glyph import gripper_segments, score_colours

CLOUD_POINT_M = 0.006        # drawn point size (the view draws every 4th row and column)
GRIPPER_LINE_M = 0.002       # candidate grippers
BEST_LINE_M = 0.004          # the top-1 (and the chosen one)
CHOSEN_RGB = (255, 200, 0)   # the candidate the executor chose
PATH_LINE_M = 0.003
# Heights of the cloud's colour map [m, world z]: the table top is at 0.20 m; objects stand
# a few centimetres on it.
COLOUR_Z_RANGE_M = (0.18, 0.35)


def load_urdf(text: str) -> yourdfpy.URDF:
    """A URDF text as yourdfpy reads it; file:// and plain mesh paths load, others are skipped
    (package:// needs a ROS package path this view does not have)."""
    def mesh_path(fname: str) -> str:
        return fname.removeprefix("file://")

    return yourdfpy.URDF.load(io.StringIO(text), filename_handler=mesh_path,
                              load_meshes=True, build_collision_scene_graph=False)


def height_colours(points: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of world points by height (viridis over COLOUR_Z_RANGE_M)."""
    lo, hi = COLOUR_Z_RANGE_M
    v = np.clip((points[:, 2] - lo) / (hi - lo), 0.0, 1.0)
    return (255 * colormaps["viridis"](v)[:, :3]).astype(np.uint8)


class StackScene:
    """The viser scene and side panel; every method takes plain arrays and may be called from
    any thread (viser queues what it sends)."""

    def __init__(self, server: viser.ViserServer, title: str):
        self.server = server
        server.scene.set_up_direction("+z")
        server.initial_camera.position = (1.05, 0.6, 0.6)
        server.initial_camera.look_at = (0.45, 0.0, 0.2)
        server.scene.add_grid("/ground", width=1.6, height=1.6, cell_size=0.1, plane="xy")
        self.robot: ViserUrdf | None = None
        self._cloud: viser.PointCloudHandle | None = None
        self._joint_names: tuple[str, ...] = ()
        self.title = server.gui.add_markdown(f"**{title}**")
        self.stage = server.gui.add_markdown("stage: -")
        self.answer = server.gui.add_markdown("last answer: -")
        self.stats = server.gui.add_markdown("cloud: -")

    # -- robot ----------------------------------------------------------------------------
    def show_robot(self, urdf_text: str) -> None:
        if self.robot is not None:
            self.robot.remove()
        self.robot = ViserUrdf(self.server, load_urdf(urdf_text), root_node_name="/robot")
        self._joint_names = tuple(self.robot.get_actuated_joint_names())

    def show_joints(self, positions: dict[str, float]) -> None:
        """Moves the robot; joints not named keep their position."""
        if self.robot is None:
            return
        cfg = [positions.get(n, 0.0) for n in self._joint_names]
        self.robot.update_cfg(np.asarray(cfg, dtype=np.float64))

    # -- data -----------------------------------------------------------------------------
    def show_cloud(self, points_world: np.ndarray, stats: str) -> None:
        """Replaces the cloud's points in place: a new scene node per cloud would make the
        browser build (and fade in) a new object every time."""
        points, colours = points_world.astype(np.float32), height_colours(points_world)
        if self._cloud is None:
            self._cloud = self.server.scene.add_point_cloud("/cloud", points, colours,
                                                            point_size=CLOUD_POINT_M, point_shape="square")
        else:
            self._cloud.points, self._cloud.colors = points, colours
        self.stats.content = stats

    def show_grasps(self, rotations: np.ndarray, translations: np.ndarray, widths: np.ndarray,
                    depths: np.ndarray, scores: np.ndarray) -> None:
        """The top-K grippers, best first, coloured by score; the top-1 drawn thicker."""
        if len(scores) == 0:
            self._remove("/grasps/others", "/grasps/best")
            return
        segments = np.stack([gripper_segments(R, t, w, d)
                             for R, t, w, d in zip(rotations, translations, widths, depths)])
        colours = np.repeat(score_colours(scores)[:, None, None, :], segments.shape[1], axis=1)
        colours = np.repeat(colours, 2, axis=2)
        self.server.scene.add_line_segments("/grasps/best", segments[0], colours[0],
                                            thickness=BEST_LINE_M)
        if len(scores) > 1:
            self.server.scene.add_line_segments("/grasps/others", segments[1:].reshape(-1, 2, 3),
                                                colours[1:].reshape(-1, 2, 3), thickness=GRIPPER_LINE_M)
        else:
            self._remove("/grasps/others")

    def show_chosen(self, R: np.ndarray | None, t: np.ndarray | None, width_m: float = 0.0,
                    depth_m: float = 0.02) -> None:
        """The candidate the executor chose (None: none chosen)."""
        if R is None:
            self._remove("/chosen", "/chosen_label")
            return
        segments = gripper_segments(R, t, width_m, depth_m)
        self.server.scene.add_line_segments("/chosen", segments, CHOSEN_RGB, thickness=BEST_LINE_M)
        self.server.scene.add_label("/chosen_label", f"chosen, {width_m * 1e3:.0f} mm",
                                    position=tuple(float(v) for v in t - 0.06 * R[:, 0]))

    def show_paths(self, paths: dict[str, tuple[np.ndarray, tuple[int, int, int]]]) -> None:
        """Polylines name -> ((N, 3) points, rgb), replacing the previous set."""
        self._remove("/path")
        for name, (points, rgb) in paths.items():
            if len(points) < 2:
                continue
            segments = np.stack([points[:-1], points[1:]], axis=1)
            self.server.scene.add_line_segments(f"/path/{name}", segments, rgb, thickness=PATH_LINE_M)

    # -- text -----------------------------------------------------------------------------
    def show_stage(self, text: str) -> None:
        self.stage.content = f"stage: {text}"

    def show_answer(self, text: str) -> None:
        lines = text.splitlines()
        self.answer.content = "last answer: **" + lines[0] + "**  \n" + "  \n".join(lines[1:])

    def _remove(self, *names: str) -> None:
        for name in names:
            self.server.scene.remove_by_name(name)


def client_dir() -> Path:
    """Where the viser wheel keeps its built web client (served from here, no network)."""
    return Path(viser.__file__).parent / "client" / "build"
