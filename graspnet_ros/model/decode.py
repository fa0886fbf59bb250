"""pred_decode: network end_points -> (M, 17) grasp rows in the graspnetAPI layout.

Same steps and order as graspnet-baseline's ``pred_decode``: argmax over the 12 angle
classes (gather score, width, tolerance), argmax of that score over the 4 depths (gather
again), keep seeds whose objectness argmax is 1, then ``score * tolerance / 0.05``.
``object_mask`` may replace that objectness test (the detector's support-plane prior).
"""

from __future__ import annotations

import numpy as np
import torch

from graspnet_ros.model.graspnet import NUM_ANGLE, batch_viewpoint_params_to_matrix

GRASP_MAX_WIDTH = 0.1  # m, clamp of the decoded width
GRASP_MAX_TOLERANCE = 0.05  # normaliser of the tolerance head
GRASP_HEIGHT = 0.02  # m, constant finger-thickness field of the layout
WIDTH_SCALE = 1.2  # dataset habit of the baseline; the width is logged, not executed
DEPTH_STEP = 0.01  # m per depth class


def pred_decode(end_points: dict, object_mask: torch.Tensor | None = None) -> list[torch.Tensor]:
    """Decode every cloud of the batch.

    Args:
        object_mask: (B, S) bool, the seeds to decode; None: those the network's objectness
            calls an object.

    Returns:
        list (one per batch element) of (M, 17) float32 tensors in the row layout of
        graspnet_ros.grasp_rows, M <= seeds.
    """
    batch_size = len(end_points["point_clouds"])
    preds = []
    for i in range(batch_size):
        objectness_score = end_points["objectness_score"][i].float()  # (2,S)
        grasp_score = end_points["grasp_score_pred"][i].float()  # (A,S,D)
        grasp_center = end_points["fp2_xyz"][i].float()  # (S,3)
        approaching = -end_points["grasp_top_view_xyz"][i].float()  # (S,3)
        angle_cls = end_points["grasp_angle_cls_pred"][i]
        grasp_width = WIDTH_SCALE * end_points["grasp_width_pred"][i]
        grasp_width = torch.clamp(grasp_width, min=0, max=GRASP_MAX_WIDTH)
        grasp_tolerance = end_points["grasp_tolerance_pred"][i]

        # angle: argmax over the class dimension, then gather per (seed, depth)
        angle_class = torch.argmax(angle_cls, 0)  # (S,D)
        grasp_angle = angle_class.float() / NUM_ANGLE * np.pi
        ac = angle_class.unsqueeze(0)
        grasp_score = torch.gather(grasp_score, 0, ac).squeeze(0)
        grasp_width = torch.gather(grasp_width, 0, ac).squeeze(0)
        grasp_tolerance = torch.gather(grasp_tolerance, 0, ac).squeeze(0)

        # depth: argmax of the score over the depth classes
        depth_class = torch.argmax(grasp_score, 1, keepdim=True)  # (S,1)
        grasp_depth = (depth_class.float() + 1) * DEPTH_STEP
        grasp_score = torch.gather(grasp_score, 1, depth_class)
        grasp_angle = torch.gather(grasp_angle, 1, depth_class)
        grasp_width = torch.gather(grasp_width, 1, depth_class)
        grasp_tolerance = torch.gather(grasp_tolerance, 1, depth_class)

        # objectness
        mask = torch.argmax(objectness_score, 0) == 1 if object_mask is None else object_mask[i]
        grasp_score = grasp_score[mask]
        grasp_width = grasp_width[mask]
        grasp_depth = grasp_depth[mask]
        approaching = approaching[mask]
        grasp_angle = grasp_angle[mask]
        grasp_center = grasp_center[mask]
        grasp_tolerance = grasp_tolerance[mask]
        grasp_score = grasp_score * grasp_tolerance / GRASP_MAX_TOLERANCE

        ns = grasp_angle.size(0)
        rotation = batch_viewpoint_params_to_matrix(approaching.view(ns, 3), grasp_angle.view(ns)).view(ns, 9)
        height = GRASP_HEIGHT * torch.ones_like(grasp_score)
        obj_ids = -1 * torch.ones_like(grasp_score)
        preds.append(torch.cat([grasp_score, grasp_width, height, grasp_depth, rotation, grasp_center, obj_ids],
                               dim=-1))
    return preds
