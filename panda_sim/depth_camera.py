"""RealSense-like depth camera: intrinsics, pybullet TinyRenderer depth, noise, back-projection (no ROS)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

# Optical frame (z forward, x right, y down) -> OpenGL eye frame (z back, y up).
_OPTICAL_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels, ROS convention: pixel (u, v) has its centre at integer
    coordinates, so a centred principal point is (W/2 - 0.5, H/2 - 0.5)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_vfov(cls, width: int = 640, height: int = 480, vfov_deg: float = 58.0) -> CameraIntrinsics:
        """Square pixels (fx = fy) from the vertical field of view; centred principal point.
        640x480 with vfov 58 deg: fx = fy = 433.0 px (hfov 72.9 deg)."""
        f = (height / 2.0) / math.tan(math.radians(vfov_deg) / 2.0)
        return cls(width, height, f, f, width / 2.0 - 0.5, height / 2.0 - 0.5)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass(frozen=True)
class DepthNoise:
    """Stereo-like depth noise. Disparity d = fx * baseline / z gets Gaussian noise of
    sigma_disparity_px (RealSense D4xx subpixel RMS ~0.05-0.1 px), so the depth error grows
    with z^2: sigma_z = z^2 * sigma_d / (fx * baseline) (0.45 mm at 0.35 m with defaults).
    dropout is the fraction of valid pixels randomly lost (holes)."""

    enabled: bool = True
    baseline_m: float = 0.050
    sigma_disparity_px: float = 0.08
    dropout: float = 0.0

    def apply(self, depth_m: np.ndarray, fx: float, rng: np.random.Generator) -> np.ndarray:
        if not self.enabled:
            return depth_m
        out = depth_m.copy()
        valid = np.isfinite(out)
        z = out[valid]
        disp = fx * self.baseline_m / z + rng.normal(0.0, self.sigma_disparity_px, z.shape)
        z = fx * self.baseline_m / np.maximum(disp, 1e-6)
        if self.dropout > 0:
            z[rng.random(z.shape) < self.dropout] = np.nan
        out[valid] = z
        return out


def view_matrix(T_world_optical: np.ndarray) -> list[float]:
    """pybullet view matrix (column-major 16) for a camera whose optical frame is at T."""
    V = np.linalg.inv(np.asarray(T_world_optical) @ _OPTICAL_TO_GL)
    return V.T.reshape(-1).tolist()


def projection_matrix(intr: CameraIntrinsics, near_m: float, far_m: float) -> list[float]:
    """OpenGL projection (column-major 16) that reproduces intr exactly. Measured: the
    TinyRenderer samples image column u at window x = u and image row v (row 0 at the top)
    at window y = H - 1 - v, i.e. at integer window coordinates, not pixel centres; the
    terms below put the ray through (u, v) = (cx, cy) on the optical axis."""
    W, H = intr.width, intr.height
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * intr.fx / W
    P[1, 1] = 2.0 * intr.fy / H
    P[0, 2] = 1.0 - 2.0 * intr.cx / W
    P[1, 2] = 2.0 * (intr.cy + 1.0) / H - 1.0
    P[2, 2] = -(far_m + near_m) / (far_m - near_m)
    P[2, 3] = -2.0 * far_m * near_m / (far_m - near_m)
    P[3, 2] = -1.0
    return P.T.reshape(-1).tolist()


def buffer_to_depth(buf: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """OpenGL depth buffer (0..1) -> metric z along the optical axis [m]; background = inf."""
    buf = np.asarray(buf, dtype=np.float64)
    z = far_m * near_m / (far_m - (far_m - near_m) * buf)
    z[buf >= 1.0 - 1e-7] = np.inf
    return z


def depth_to_points(depth_m: np.ndarray, intr: CameraIntrinsics,
                    min_range_m: float, max_range_m: float) -> np.ndarray:
    """Back-projects a (H, W) depth image to an (N, 3) float32 cloud in the optical frame,
    dropping NaN/inf and pixels outside [min_range_m, max_range_m] (z)."""
    H, W = depth_m.shape
    v, u = np.indices((H, W))
    z = depth_m
    ok = np.isfinite(z) & (z >= min_range_m) & (z <= max_range_m)
    z = z[ok]
    x = (u[ok] - intr.cx) * z / intr.fx
    y = (v[ok] - intr.cy) * z / intr.fy
    return np.stack([x, y, z], axis=1).astype(np.float32)


@dataclass
class DepthCamera:
    """Eye-in-hand depth camera rendered with pybullet's TinyRenderer (works headless)."""

    intr: CameraIntrinsics
    near_m: float = 0.05       # render clip planes; the sensor's own range is below
    far_m: float = 3.0
    min_range_m: float = 0.10  # D435-like minimum z at 640x480
    max_range_m: float = 2.0
    noise: DepthNoise = DepthNoise(enabled=False)
    seed: int = 0

    def __post_init__(self):
        self._proj = projection_matrix(self.intr, self.near_m, self.far_m)
        self.rng = np.random.default_rng(self.seed)

    def render_depth(self, client: int, T_world_optical: np.ndarray) -> np.ndarray:
        """Metric depth image (H, W) [m] seen from T_world_optical (4x4, optical frame)."""
        _, _, _, buf, _ = p.getCameraImage(
            self.intr.width, self.intr.height, view_matrix(T_world_optical), self._proj,
            renderer=p.ER_TINY_RENDERER, flags=p.ER_NO_SEGMENTATION_MASK, shadow=0,
            physicsClientId=client)
        buf = np.reshape(np.asarray(buf, dtype=np.float32), (self.intr.height, self.intr.width))
        depth = buffer_to_depth(buf, self.near_m, self.far_m)
        return self.noise.apply(depth, self.intr.fx, self.rng)

    def capture(self, client: int, T_world_optical: np.ndarray) -> np.ndarray:
        """(N, 3) float32 points in the optical frame, invalid pixels dropped."""
        return depth_to_points(self.render_depth(client, T_world_optical), self.intr,
                               self.min_range_m, self.max_range_m)
