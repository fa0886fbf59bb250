"""One detection cycle without ROS: cloud frame, crop in world, camera-frame input, world grasps.

`GraspPipeline.process`: finite (N,3) points in the cloud's frame -> working range of the
camera (graspnet_ros.cloud_checks: too many points outside refuse the cloud, the others
outside are dropped) -> crop box in world (a crop without the table plane is warned about) ->
camera frame -> the detector (with the support plane z = `support_z` in the camera frame,
for its objectness prior; it returns at most top_k grasps, best first) -> world. A cycle
without grasps says why, in the stage where they ran out. With `fuse_views` > 1 the cropped
cloud joins a graspnet_ros.view_fusion.ViewMemory, and while the camera stands still the
detector runs on the merge of the remembered views, in the newest camera's frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from graspnet_ros import grasp_rows as gr
from graspnet_ros.cloud_checks import Finding, range_check, support_plane_finding
from graspnet_ros.detector_params import DetectorParams, shared_values
from graspnet_ros.pointcloud import crop_box_mask
from graspnet_ros.support_plane import support_plane_in_camera
from graspnet_ros.view_fusion import View, ViewMemory
from panda_description import CAMERA_FRAME, WORLD_FRAME
from ros_common.params import live_names
from ros_common.transforms import invert_transform, transform_points

WORLD_ALIASES = (WORLD_FRAME, "panda_link0")


class UnknownFrame(LookupError):
    pass


def cloud_frame_pose(frame_id: str, q: np.ndarray, kinematics,
                     world_frames: tuple[str, ...] = WORLD_ALIASES) -> np.ndarray:
    """4x4 pose in world of the frame a cloud is expressed in, at joint positions q, by
    forward kinematics (the robot model's base standing at world).

    camera_optical_frame, the names of world and of the base (`world_frames`) and any frame
    of the Panda model are known; anything else raises UnknownFrame.
    """
    frame = frame_id.lstrip("/")
    if frame == CAMERA_FRAME:
        return kinematics.camera_pose(q)
    if frame in world_frames:
        return np.eye(4)
    try:
        return kinematics.fk(q, frame)
    except KeyError:
        raise UnknownFrame(f"unknown frame '{frame_id}' (expected {CAMERA_FRAME}, "
                           f"{' or '.join(world_frames)} or a frame of the Panda model)") from None


@dataclass
class CycleResult:
    """What one cycle did. grasps: (K,17) in world, score-descending (empty: see reason)."""

    grasps: np.ndarray
    reason: str = ""               # why there are no grasps ("" when there are)
    reason_key: str = ""           # a short key for per-reason log throttling
    refused: bool = False          # the cloud is implausible (reason says why): not run
    warnings: list[Finding] = field(default_factory=list)   # plausibility, not refusing
    counts: dict[str, int] = field(default_factory=dict)
    timings_ms: dict[str, float] = field(default_factory=dict)
    detector_counts: dict[str, int] = field(default_factory=dict)
    detector_timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return len(self.grasps) > 0

    def diagnostic(self) -> str:
        c, dc, dt = self.counts, self.detector_counts, self.detector_timings_ms
        top = f"{self.grasps[0, 0]:.3f}" if self.ok else "-"
        if self.refused:
            return (f"points in {c.get('in', 0)} (finite {c.get('finite', 0)}): refused "
                    f"({self.reason_key}), not run; cycle {self.timings_ms.get('total', 0.0):.0f} ms")
        dropped = c.get("out_of_range", 0) + c.get("zero", 0)
        dropped = (f", {c.get('out_of_range', 0)} out of range and {c.get('zero', 0)} at "
                   f"(0, 0, 0) dropped" if dropped else "")
        fused = (f" -> {c['fused']} points of {c['views']} view(s) merged in "
                 f"{self.timings_ms.get('fuse', 0.0):.0f} ms" if "views" in c else "")
        return (f"points in {c.get('in', 0)} (finite {c.get('finite', 0)}{dropped}) -> crop "
                f"{c.get('cropped', 0)}{fused}; inference {self.timings_ms.get('detect', 0.0):.0f} ms "
                f"(network {dt.get('network', 0.0):.0f}, collision {dt.get('collision', 0.0):.0f}, "
                f"nms {dt.get('nms', 0.0):.0f}); candidates {dc.get('decoded', 0)} -> "
                f"collision-free {dc.get('collision_free', 0)} (of {dc.get('collision_checked', 0)} "
                f"checked, best first) -> NMS {dc.get('after_nms', 0)} "
                f"-> top-K {len(self.grasps)}; top score {top}; read "
                f"{self.timings_ms.get('read', 0.0):.0f} ms, cycle "
                f"{self.timings_ms.get('total', 0.0):.0f} ms")


# what the collision filter tested, for the reason given when every grasp collides
COLLIDER_WORDS = {"panda": "the open Panda hand: fingers, housing or approach corridor",
                  "graspnet": "graspnet-baseline's thin fingers at the predicted width"}


def no_grasp_reason(n_points: int, counts: dict[str, int], max_object_prob: float | None,
                    collision_model: str = "panda", min_object_height: float = 0.0,
                    support_z: float | None = None) -> str:
    """Why a detection gave nothing, in the stage where the grasps ran out."""
    text = (f"the detector found no grasp in {n_points} cropped points (decoded "
            f"{counts.get('decoded', 0)}, collision-free {counts.get('collision_free', 0)}, "
            f"after NMS {counts.get('after_nms', 0)})")
    if counts.get("decoded", 0) == 0 and max_object_prob is not None:
        text += (": the network took none of its seed points for an object (highest "
                 f"object probability {max_object_prob:.0%})")
        if min_object_height > 0 and support_z is not None:
            text += (f", and no seed stands more than {min_object_height} m above the support "
                     f"plane z = {support_z} m (world)")
        return text
    if counts.get("decoded", 0) > 0 and counts.get("collision_free", 0) == 0:
        return (text + f": every decoded grasp collides with the cloud "
                f"({COLLIDER_WORDS.get(collision_model, collision_model)}; collision_model "
                f"'{collision_model}')")
    return text


class GraspPipeline:
    """One detection cycle on a cloud already read from its message (no ROS here).

    `detector` has `config` (a dataclass such as grasp_detector.DetectorConfig, read at each
    detect()) and `detect(cloud, support_plane=...)` returning at most config.top_k grasps,
    best first.
    """

    def __init__(self, params: DetectorParams, detector):
        self.detector = detector
        self.views = ViewMemory(params.fuse_views)
        self.use(params)

    def use(self, params: DetectorParams) -> None:
        """The parameters of the next cycles. The live ones the detector reads per detection
        (top_k, min_object_height) go into its config too, so a change reaches its cut. A
        change of fuse_views empties the view memory: whoever changes it knows whether the
        scene may have changed since."""
        if params.fuse_views != self.views.max_views:
            self.views = ViewMemory(params.fuse_views)
        self.params = params
        config = self.detector.config
        self.detector.config = replace(config, **shared_values(type(config), params,
                                                               live_names(DetectorParams)))

    def process(self, points: np.ndarray, n_in: int, T_world_cloud: np.ndarray,
                T_world_cam: np.ndarray, stamp_ns: int = 0) -> CycleResult:
        """points: finite (N,3) in the cloud's frame; n_in: points in the message; stamp_ns:
        the cloud's stamp (kept with its view when views are fused)."""
        p = self.params
        t0 = time.perf_counter()
        res = CycleResult(gr.empty_rows(), counts={"in": int(n_in), "finite": len(points)})
        if len(points) == 0:
            res.reason_key = "empty" if n_in == 0 else "no_finite"
            res.reason = ("the cloud is empty" if n_in == 0 else
                          f"the cloud has no finite points (all {n_in} are NaN/Inf)")
            return self._done(res, t0)
        T_cloud_cam = self._cloud_to_camera(T_world_cloud, T_world_cam)
        ranges = range_check(points, p.min_range_m, p.max_range_m, p.max_out_of_range_share,
                             origin=None if T_cloud_cam is None else T_cloud_cam[:3, 3])
        res.counts.update(out_of_range=ranges.out_of_range, zero=ranges.zero)
        if ranges.finding is not None:
            res.refused, res.reason_key, res.reason = True, "range", ranges.finding.text
            return self._done(res, t0)
        if not ranges.keep.all():
            points = points[ranges.keep]
        mask = crop_box_mask(points, p.crop_lower, p.crop_upper, T=T_world_cloud)
        res.counts["cropped"] = int(mask.sum())
        if not mask.any():
            res.reason_key = "crop"
            res.reason = (f"no point of {len(points)} lies in the crop box "
                          f"x[{p.crop_x_min}, {p.crop_x_max}] y[{p.crop_y_min}, {p.crop_y_max}] "
                          f"z[{p.crop_z_min}, {p.crop_z_max}] (world)")
            return self._done(res, t0)
        T = np.asarray(T_world_cloud, dtype=np.float64)
        table = support_plane_finding(points[mask] @ T[2, :3] + T[2, 3], p.support_z,
                                      p.support_plane_tolerance_m)
        if table is not None:
            res.warnings.append(table)
        if p.fuse_views > 1:
            cam = self._fused_camera_points(res, points[mask], stamp_ns, T_world_cloud,
                                            T_world_cam)
        else:
            cam = self._camera_points(points, mask, T_world_cloud, T_world_cam)
        t1 = time.perf_counter()
        out = self.detector.detect(cam, support_plane=support_plane_in_camera(T_world_cam,
                                                                              p.support_z))
        res.timings_ms["detect"] = (time.perf_counter() - t1) * 1e3
        res.detector_counts = dict(getattr(out, "counts", {}) or {})
        res.detector_timings_ms = dict(getattr(out, "timings_ms", {}) or {})
        rows = gr.as_rows(out.grasps)
        rows = rows[np.isfinite(rows).all(axis=1)]
        if len(rows) == 0:
            res.reason_key = "no_grasp"
            res.reason = no_grasp_reason(len(cam), res.detector_counts,
                                         getattr(out, "max_object_prob", None), p.collision_model,
                                         p.min_object_height, p.support_z)
            return self._done(res, t0)
        res.grasps = gr.transform_rows(rows, T_world_cam)
        return self._done(res, t0)

    @staticmethod
    def _cloud_to_camera(T_world_cloud: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray | None:
        """The camera's pose in the cloud's frame; None for a camera-frame cloud."""
        T = invert_transform(T_world_cloud) @ np.asarray(T_world_cam, dtype=np.float64)
        return None if np.allclose(T, np.eye(4), rtol=0.0, atol=1e-9) else T

    def _fused_camera_points(self, res: CycleResult, cropped: np.ndarray, stamp_ns: int,
                             T_world_cloud: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
        """The merged views in the camera frame when this cloud joined the memory (the
        camera stood still), else this cloud alone; counts views and merged points."""
        t0 = time.perf_counter()
        world = transform_points(cropped, np.asarray(T_world_cloud, dtype=np.float64))
        view = View(stamp_ns, np.asarray(T_world_cam, dtype=np.float64), world.astype(np.float32))
        if self.views.offer(view):
            world = self.views.merged(self.params.voxel_size)
        res.counts.update(views=len(self.views), fused=len(world))
        res.timings_ms["fuse"] = (time.perf_counter() - t0) * 1e3
        return transform_points(world, invert_transform(view.T_world_cam))

    @staticmethod
    def _camera_points(points: np.ndarray, mask: np.ndarray, T_world_cloud: np.ndarray,
                       T_world_cam: np.ndarray) -> np.ndarray:
        """The cropped points in the camera frame (a camera-frame cloud stays bit for bit)."""
        T_cam_cloud = invert_transform(T_world_cam) @ T_world_cloud
        if np.allclose(T_cam_cloud, np.eye(4), rtol=0.0, atol=1e-12):
            T_cam_cloud = np.eye(4)
        return transform_points(points[mask] if not mask.all() else points, T_cam_cloud)

    @staticmethod
    def _done(res: CycleResult, t0: float) -> CycleResult:
        res.timings_ms["total"] = (time.perf_counter() - t0) * 1e3
        return res
