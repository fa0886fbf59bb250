"""torch Dataset over generated scene files: one item = one camera view of one scene.

An item, in the camera optical frame (the network's input frame):

- point_clouds (num_point, 3) float32: the view's cropped, voxelised cloud resampled to
  exactly num_point points like the detector (subset without replacement, or all points +
  duplicates; never zeros).
- objectness_label (num_point,) int64: 1 on object points (segmentation), 0 elsewhere.
- point_obj (num_point,) int64: the object index of each point (meta["objects"]), -1 = table.
- grasp_points (Np, 3) float32: the scene's grasp points visible in this view (a cloud
  point of the same object within 1 cm: graspnet's remove_invisible_grasp_points).
- grasp_level / grasp_width / grasp_tolerance (Np, V, A, D) uint8: the labels with views
  and in-plane angles re-indexed to the camera frame's own template grid: entry (j, k) is
  the world label of the template grasp nearest to camera template (j, k) expressed in
  world. So a label (j, k) is exactly the grasp the network's view j / angle class k means
  at inference (the baseline instead keeps object-frame angles and crops with the
  transformed object-frame template during training).
- grasp_view_score (Np, V) float32: max over angles and depths of the score target.

Units: level as in labels.py; width in scenes.WIDTH_UNIT, tolerance in TOLERANCE_UNIT;
loss.py converts. Scenes tagged split 'unseen' (held-out meshes 800-999) are refused
unless allow_unseen=True (evaluation only).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch.utils.data import Dataset

from graspnet_ros.grasp_detector import resample_indices  # the detector's own sampling, order included
from graspnet_train.labels import NUM_ANGLE, NUM_VIEW, score_from_level, template_rotations
from graspnet_train.scenes import EVAL_MESH_FIRST, HeldOutObjectError

_R_TEMPLATES = template_rotations(NUM_VIEW, NUM_ANGLE)  # (V, A, 3, 3)


def camera_label_index(R_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vmap, amap), each (V, A): camera template (j, k) <- world template (vmap, amap)."""
    V, A = _R_TEMPLATES.shape[:2]
    Rw = np.einsum("ij,vajk->vaik", R_wc, _R_TEMPLATES)        # camera templates in world
    approach_w = Rw[:, 0, :, 0]                                 # (V, 3)
    world_approach = _R_TEMPLATES[:, 0, :, 0]
    vi = np.argmax(approach_w @ world_approach.T, axis=1)      # nearest world view per camera view
    y0 = _R_TEMPLATES[vi, 0, :, 1]                              # (V, 3) world template frames
    z0 = _R_TEMPLATES[vi, 0, :, 2]
    closing = Rw[:, :, :, 1]                                    # (V, A, 3)
    theta = np.arctan2(np.einsum("vak,vk->va", closing, z0), np.einsum("vak,vk->va", closing, y0))
    amap = np.round(np.mod(theta, np.pi) / (np.pi / A)).astype(np.int64) % A
    vmap = np.repeat(vi[:, None], A, axis=1)
    return vmap, amap


def scene_files(root, split: str | None = None, allow_unseen: bool = False) -> list[Path]:
    """Scene files under root (sorted), optionally only those of a split."""
    out = []
    for f in sorted(Path(root).glob("scene_*.npz")):
        with np.load(f, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
        check_scene_allowed(meta, allow_unseen, f)
        if split is None or meta["split"] == split:
            out.append(f)
    return out


def check_scene_allowed(meta: dict, allow_unseen: bool, where="scene") -> None:
    if allow_unseen:
        return
    held = [o["mesh_id"] for o in meta["objects"] if o.get("mesh_id") is not None
            and o["mesh_id"] >= EVAL_MESH_FIRST]
    if meta.get("split") == "unseen" or held:
        raise HeldOutObjectError(f"{where}: held-out evaluation objects {held} (split "
                                 f"{meta.get('split')}) may not be used for training or tuning")


class GraspViewDataset(Dataset):
    """Items = (scene file, view). `seed` makes the point sampling reproducible: item i of
    epoch e always draws the same points (call set_epoch(e) each epoch)."""

    def __init__(self, files, num_point: int = 20000, seed: int = 0, allow_unseen: bool = False,
                 views: list[int] | None = None, cache_labels: bool = False,
                 visible_dist: float = 0.01):
        self.files = [Path(f) for f in files]
        self.num_point = num_point
        self.seed = seed
        self.epoch = 0
        self.allow_unseen = allow_unseen
        self.visible_dist = visible_dist
        self.items: list[tuple[int, int]] = []
        self.metas = []
        self._cache: dict[int, dict] = {}
        self.cache_labels = cache_labels
        for fi, f in enumerate(self.files):
            with np.load(f, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                nv = int(z["num_views"])
            check_scene_allowed(meta, allow_unseen, f)
            self.metas.append(meta)
            for v in range(nv):
                if views is None or v in views:
                    self.items.append((fi, v))

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.items)

    def _scene(self, fi: int) -> dict:
        if fi in self._cache:
            return self._cache[fi]
        with np.load(self.files[fi], allow_pickle=False) as z:
            d = {k: z[k] for k in z.files if k != "meta"}
        if self.cache_labels:
            self._cache[fi] = d
        return d

    def __getitem__(self, i: int) -> dict:
        fi, v = self.items[i]
        d = self._scene(fi)
        cloud = d[f"view{v}_cloud"]
        obj = d[f"view{v}_obj"].astype(np.int64)
        T_wc = d[f"view{v}_T_wc"]
        rng = np.random.default_rng([self.seed, self.epoch, i])
        idx = resample_indices(len(cloud), self.num_point, rng)
        pc = cloud[idx].astype(np.float32)
        objectness = (obj[idx] >= 0).astype(np.int64)

        # grasp points into the camera frame, only those visible in this view
        R_wc, t_wc = T_wc[:3, :3], T_wc[:3, 3]
        gp_w = d["grasp_points"].astype(np.float64)
        gobj = d["grasp_obj"].astype(np.int64)
        gp_c = (gp_w - t_wc) @ R_wc
        vis = np.zeros(len(gp_c), bool)
        for o in np.unique(gobj):
            pts = cloud[obj == o]
            sel = gobj == o
            if len(pts):
                dist, _ = cKDTree(pts).query(gp_c[sel], distance_upper_bound=self.visible_dist)
                vis[np.flatnonzero(sel)[np.isfinite(dist)]] = True
        keep = np.flatnonzero(vis)
        vmap, amap = camera_label_index(R_wc)
        level = d["level"][keep][:, vmap, amap]                    # (Np, V, A, D)
        width = d["width"][keep][:, vmap, amap]
        tol = d["tolerance"][keep][:, vmap, amap]
        view_score = score_from_level(level).reshape(len(keep), level.shape[1], -1).max(axis=2)
        return dict(point_clouds=torch.from_numpy(pc), objectness_label=torch.from_numpy(objectness),
                    point_obj=torch.from_numpy(obj[idx]),
                    grasp_points=torch.from_numpy(gp_c[keep].astype(np.float32)),
                    grasp_obj=torch.from_numpy(gobj[keep]),
                    grasp_level=torch.from_numpy(np.ascontiguousarray(level)),
                    grasp_width=torch.from_numpy(np.ascontiguousarray(width)),
                    grasp_tolerance=torch.from_numpy(np.ascontiguousarray(tol)),
                    grasp_view_score=torch.from_numpy(view_score.astype(np.float32)),
                    T_wc=torch.from_numpy(T_wc.astype(np.float32)),
                    scene_seed=int(self.metas[fi]["seed"]), view=int(v))


def collate(batch: list[dict]) -> dict:
    """Stacks the fixed-size tensors; per-sample lists for the variable-size labels."""
    out = {}
    for k in ("point_clouds", "objectness_label", "T_wc"):
        out[k] = torch.stack([b[k] for b in batch])
    for k in ("grasp_points", "grasp_obj", "grasp_level", "grasp_width", "grasp_tolerance",
              "grasp_view_score", "scene_seed", "view"):
        out[k] = [b[k] for b in batch]
    return out
