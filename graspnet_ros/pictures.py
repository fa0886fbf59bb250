"""Headless pictures of a frame's grasps: the cloud plus the top-K grippers, as one PNG.

The gripper is graspnet_ros.grasp_glyph's, the same the RViz markers draw.

Rendering is a small orthographic projection drawn with matplotlib's Agg canvas (no
display, no EGL): cloud points and gripper faces are split into depth layers and painted
far to near, so a finger behind the object is hidden by it. Grippers are neutral grey with
a warm finger base; the score colour (blue = lowest, red = highest *within the drawn
top-K*, since regressed scores often crowd together) goes on the outlines and the grasp
point; the top-1 is opaque, outlined thick and labelled.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from graspnet_ros import grasp_rows as gr
from graspnet_ros.grasp_glyph import BOX_EDGES, BOX_FACES, DEPTH_BASE, PART_NAMES, PART_RGB, gripper_boxes


def score_colors(scores: np.ndarray, cmap: str = "coolwarm") -> tuple[np.ndarray, np.ndarray]:
    """(K, 4) RGBA and the (K,) normalised values: scores mapped within their own range.

    The lowest of the given scores is 0 (blue), the highest 1 (red); when they are all
    equal every value is 1. Pass only the drawn top-K so the colours spread over them.
    """
    import matplotlib

    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if s.size == 0:
        return np.zeros((0, 4)), np.zeros(0)
    lo, hi = float(np.min(s)), float(np.max(s))
    norm = np.ones_like(s) if not hi > lo else (s - lo) / (hi - lo)
    return matplotlib.colormaps[cmap](norm), norm


# --- projection ------------------------------------------------------------------------

def _up_frame(up) -> np.ndarray:
    """Rotation A (rows) taking the 'up' vector to +z; keeps x when up is +-z."""
    u = np.asarray(up, dtype=np.float64).reshape(3)
    u = u / np.linalg.norm(u)
    ref = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
    x = ref - u * (ref @ u)
    x /= np.linalg.norm(x)
    y = np.cross(u, x)
    return np.stack([x, y, u])


def _view_matrix(elev_deg: float, azim_deg: float) -> np.ndarray:
    """Rows: screen right, screen up, towards the viewer (in the up-aligned frame)."""
    el, az = math.radians(elev_deg), math.radians(azim_deg)
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.array([-math.sin(az), math.cos(az), 0.0])
    return np.stack([right, np.cross(d, right), d])


def select_top_k(grasps, top_k: int) -> np.ndarray:
    """The (K, 17) rows drawn: the best ``top_k`` by score, score-descending (stable)."""
    rows = gr.as_rows(grasps)
    order = np.argsort(-rows[:, gr.SCORE], kind="stable")[: max(int(top_k), 0)]
    return rows[order]


_LIGHT = np.array([0.35, 0.45, 0.82])


def _draw_view(ax, cloud_v, cloud_c, grippers, view, *, n_layers: int, point_size: float,
               label_top: bool, axes_on: bool) -> None:
    """Paint one orthographic view. cloud_v: (N,3) up-aligned points; grippers: list of
    dicts with 'boxes' (up-aligned), 'color', 'rank', 'score'."""
    from matplotlib.collections import LineCollection, PolyCollection

    pv = cloud_v @ view.T  # u, v, depth (bigger = nearer)
    faces, face_rgba, face_depth = [], [], []
    edges, edge_rgba, edge_w, edge_depth = [], [], [], []
    for g in grippers:
        top = g["rank"] == 0
        for name, box in zip(PART_NAMES, g["boxes"]):
            bv = box @ view.T
            for loop in BOX_FACES:
                q = box[loop]
                n = np.cross(q[1] - q[0], q[3] - q[0])
                nn = np.linalg.norm(n)
                n = n / nn if nn > 0 else n
                n_view = n @ view.T
                if n_view[2] < -1e-9:  # back face
                    continue
                shade = 0.55 + 0.45 * abs(float(n @ _LIGHT / np.linalg.norm(_LIGHT)))
                rgb = np.clip(np.asarray(PART_RGB[name]) * shade, 0, 1)
                faces.append(bv[loop, :2])
                face_rgba.append((*rgb, 1.0 if top else 0.55))
                face_depth.append(bv[loop, 2].mean())
            for i, j in BOX_EDGES:
                edges.append(bv[[i, j], :2])
                edge_rgba.append((0.0, 0.0, 0.0, 1.0) if top else (0.2, 0.2, 0.2, 0.6))
                edge_w.append(0.9 if top else 0.4)
                edge_depth.append(bv[[i, j], 2].mean() + 1e-5)  # an edge wins over its face
        # approach arrow in the score colour, down the gap between the fingers: base -> tip
        a = g["approach"]
        seg = np.stack([g["t"] - a * DEPTH_BASE, g["t"] + a * g["depth"]])
        n_seg = 6
        for k in range(n_seg):  # split so the layering can hide the part inside the object
            p = seg[0] + (seg[1] - seg[0]) * np.array([[k / n_seg], [(k + 1) / n_seg]])
            pv2 = p @ view.T
            edges.append(pv2[:, :2])
            edge_rgba.append(g["color"])
            edge_w.append(3.0 if top else 2.0)
            edge_depth.append(pv2[:, 2].mean())
    all_d = np.concatenate([pv[:, 2], np.asarray(face_depth), np.asarray(edge_depth)])
    if all_d.size == 0:
        return
    bounds = np.quantile(all_d, np.linspace(0, 1, n_layers + 1))
    bounds[-1] += 1.0
    fd, ed = np.asarray(face_depth), np.asarray(edge_depth)
    for k in range(n_layers):
        lo, hi = bounds[k], bounds[k + 1]
        m = (pv[:, 2] >= lo) & (pv[:, 2] < hi)
        if np.any(m):
            idx = np.flatnonzero(m)
            idx = idx[np.argsort(pv[idx, 2], kind="stable")]
            ax.scatter(pv[idx, 0], pv[idx, 1], c=cloud_c[idx], s=point_size, marker="o",
                       linewidths=0, zorder=3 * k, rasterized=False)
        fm = np.flatnonzero((fd >= lo) & (fd < hi)) if fd.size else np.zeros(0, int)
        if fm.size:
            fm = fm[np.argsort(fd[fm], kind="stable")]
            ax.add_collection(PolyCollection([faces[i] for i in fm], facecolors=[face_rgba[i] for i in fm],
                                             edgecolors="none", zorder=3 * k + 1))
        em = np.flatnonzero((ed >= lo) & (ed < hi)) if ed.size else np.zeros(0, int)
        if em.size:
            ax.add_collection(LineCollection([edges[i] for i in em], colors=[edge_rgba[i] for i in em],
                                             linewidths=[edge_w[i] for i in em], zorder=3 * k + 2,
                                             capstyle="round"))
    firsts = [g for g in grippers if g["rank"] == 0]
    if label_top and firsts:
        g = firsts[0]
        tv = g["t"] @ view.T
        ax.annotate(f"#1  {g['score']:.4g}", xy=(tv[0], tv[1]), xytext=(18, 18), textcoords="offset points",
                    fontsize=9, fontweight="bold", zorder=10 * n_layers,
                    bbox=dict(boxstyle="round,pad=0.25", fc="white", ec=g["color"], lw=1.5, alpha=0.9),
                    arrowprops=dict(arrowstyle="-", color="black", lw=1.0))
    for g in grippers:
        tv = g["t"] @ view.T
        ax.scatter([tv[0]], [tv[1]], s=28 if g["rank"] == 0 else 12, c=[g["color"]], edgecolors="black",
                   linewidths=0.6, zorder=10 * n_layers - 1)
    ax.set_aspect("equal", adjustable="datalim")
    if not axes_on:
        ax.set_xticks([])
        ax.set_yticks([])


def _scale_bar(ax, length_m: float = 0.05) -> None:
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    bx, by = x0 + 0.05 * (x1 - x0), y0 + 0.05 * (y1 - y0)
    ax.plot([bx, bx + length_m], [by, by], color="black", lw=3, solid_capstyle="butt", zorder=1000)
    ax.text(bx + length_m / 2, by + 0.015 * (y1 - y0), f"{length_m * 100:.0f} cm", ha="center", va="bottom",
            fontsize=8, zorder=1000)


def _triad(ax, view, A, labels) -> None:
    """Small world-axis triad in the view's lower right corner."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    L = 0.07 * min(x1 - x0, y1 - y0)
    ox, oy = x1 - 0.1 * (x1 - x0), y0 + 0.12 * (y1 - y0)
    for axis, (name, col) in enumerate(zip(labels, ("tab:red", "tab:green", "tab:blue"))):
        e = np.zeros(3)
        e[axis] = 1.0
        d = (A @ e) @ view.T
        ax.annotate("", xy=(ox + L * d[0], oy + L * d[1]), xytext=(ox, oy), zorder=1000,
                    arrowprops=dict(arrowstyle="-|>", color=col, lw=1.5, mutation_scale=8))
        ax.text(ox + 1.25 * L * d[0], oy + 1.25 * L * d[1], name, color=col, fontsize=8, ha="center",
                va="center", zorder=1000)


def render_grasps_png(cloud_xyz: np.ndarray, grasps, path, title: str = "grasps", top_k: int = 10, *,
                      up=(0.0, 0.0, 1.0), crop_margin_m: float | None = 0.06, max_points: int = 25000,
                      size_px: tuple[int, int] = (1600, 760), dpi: int = 100,
                      oblique: tuple[float, float] = (32.0, -60.0), n_layers: int = 24,
                      cloud_cmap: str = "viridis", score_cmap: str = "coolwarm", seed: int = 0) -> str:
    """Write a PNG of the cloud (coloured by height) and the top-K grippers; return its path.

    Two views side by side: oblique (elevation/azimuth ``oblique`` in degrees about ``up``)
    and top-down (looking along -up, world x to the right). ``up`` is the world 'up' vector
    (panda_link0: +z; a camera optical frame: about -y or -z). The cloud is cropped to the
    drawn grippers' extent plus ``crop_margin_m`` (None: no crop) and subsampled to
    ``max_points``. The image is exactly ``size_px`` pixels. Works without a display.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    cloud = np.asarray(cloud_xyz, dtype=np.float64).reshape(-1, 3)
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    n_all = len(gr.as_rows(grasps))
    rows = select_top_k(grasps, top_k)
    A = _up_frame(up)
    default_up = np.allclose(A, np.eye(3))
    colors, _ = score_colors(rows[:, gr.SCORE], score_cmap)
    grippers = []
    for rank, (row, col) in enumerate(zip(rows, colors)):
        R, t = row[gr.ROTATION].reshape(3, 3), row[gr.TRANSLATION]
        width, depth = float(row[gr.WIDTH]), float(row[gr.DEPTH])
        boxes = [b @ A.T for b in gripper_boxes(R, t, width, depth)]
        grippers.append(dict(boxes=boxes, color=tuple(col), rank=rank, score=float(row[gr.SCORE]),
                             t=A @ t, approach=A @ R[:, 0], width=width, depth=depth))
    # draw the top-1 last within equal depths: reverse so rank 0 is appended last per layer
    grippers_draw = grippers[::-1]

    cv = cloud @ A.T
    if crop_margin_m is not None and grippers:
        corners = np.concatenate([np.concatenate(g["boxes"]) for g in grippers])
        lo, hi = corners.min(axis=0) - crop_margin_m, corners.max(axis=0) + crop_margin_m
        cv = cv[np.all((cv >= lo) & (cv <= hi), axis=1)]
    if cv.shape[0] > max_points:
        cv = cv[np.random.default_rng(seed).choice(cv.shape[0], max_points, replace=False)]
    h = cv[:, 2]
    h_lo, h_hi = (float(h.min()), float(h.max())) if h.size else (0.0, 1.0)
    if not h_hi > h_lo:
        h_hi = h_lo + 1e-3
    hnorm = Normalize(h_lo, h_hi)
    ccol = _cloud_colors(h, hnorm, cloud_cmap)

    w_in, h_in = size_px[0] / dpi, size_px[1] / dpi
    fig = Figure(figsize=(w_in, h_in), dpi=dpi)
    FigureCanvasAgg(fig)
    ax1 = fig.add_axes((0.01, 0.08, 0.46, 0.80))
    ax2 = fig.add_axes((0.52, 0.08, 0.38, 0.80))
    v_obl = _view_matrix(*oblique)
    v_top = _view_matrix(90.0, -90.0)
    pt = max(0.6, min(4.0, 4000.0 / max(cv.shape[0], 1)))
    _draw_view(ax1, cv, ccol, grippers_draw, v_obl, n_layers=n_layers, point_size=pt, label_top=True,
               axes_on=False)
    _draw_view(ax2, cv, ccol, grippers_draw, v_top, n_layers=n_layers, point_size=pt, label_top=True,
               axes_on=True)
    for ax in (ax1, ax2):
        ax.autoscale_view()
        ax.margins(0.04)
    ax1.set_title(f"oblique (elev {oblique[0]:.0f} deg, azim {oblique[1]:.0f} deg)", fontsize=10)
    ax2.set_title("top-down (looking along -up)", fontsize=10)
    ax2.set_xlabel(f"{_axis_name(A.T @ v_top[0])} (m)", fontsize=9)
    ax2.set_ylabel(f"{_axis_name(A.T @ v_top[1])} (m)", fontsize=9)
    ax2.tick_params(labelsize=8)
    _scale_bar(ax1)
    _triad(ax1, v_obl, A, ("x", "y", "z"))

    cax1 = fig.add_axes((0.915, 0.50, 0.012, 0.36))
    cb1 = fig.colorbar(ScalarMappable(hnorm, cloud_cmap), cax=cax1)
    cb1.set_label("height (m)" if default_up else "height along up (m)", fontsize=8)
    cb1.ax.tick_params(labelsize=7)
    if grippers:
        smin, smax = float(rows[:, gr.SCORE].min()), float(rows[:, gr.SCORE].max())
        cax2 = fig.add_axes((0.915, 0.10, 0.012, 0.32))
        sn = Normalize(smin, smax if smax > smin else smin + 1e-9)
        cb2 = fig.colorbar(ScalarMappable(sn, score_cmap), cax=cax2)
        cb2.set_label(f"score (within top-{len(grippers)})", fontsize=8)
        cb2.ax.tick_params(labelsize=7)
        g = grippers[0]
        sub = (f"{len(grippers)} of {n_all} grasps drawn; top-1: score {g['score']:.4f}, "
               f"width {g['width'] * 1e3:.1f} mm, depth {g['depth'] * 1e3:.1f} mm, "
               f"t = ({', '.join(f'{v:.3f}' for v in rows[0, gr.TRANSLATION])})")
    else:
        sub = "no grasps"
    fig.suptitle(title, fontsize=13, y=0.985)
    fig.text(0.5, 0.925, sub, ha="center", fontsize=9, color="0.25")
    fig.text(0.01, 0.01, "gripper: grey fingers, orange finger base; approach arrow between the fingers and "
                         "grasp point in the score colour (blue low, red high, within the drawn top-K); "
                         "opaque + labelled = top-1",
             fontsize=8, color="0.35")
    path = str(path)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, format="png")
    return path


def _axis_name(w: np.ndarray) -> str:
    """'x', '-y', ... when the world direction w is a coordinate axis, else its components."""
    i = int(np.argmax(np.abs(w)))
    if abs(abs(w[i]) - 1.0) < 1e-6:
        return ("-" if w[i] < 0 else "") + "xyz"[i]
    return "(" + ", ".join(f"{v:.2f}" for v in w) + ")"


def _cloud_colors(h: np.ndarray, norm, cmap: str) -> np.ndarray:
    import matplotlib

    rgba = matplotlib.colormaps[cmap](norm(h)) if h.size else np.zeros((0, 4))
    return rgba
