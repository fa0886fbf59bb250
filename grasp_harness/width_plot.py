"""Pictures of the width scan: s(r) per screened candidate, headless PNGs.

The functions take plain numbers (radii, spans, plateau start / end, chosen width, reason)
so they do not depend on the scan's implementation; ``plot_width_scan_result`` and
``plot_width_scans`` duck-type on WidthResult's attribute names (``rows`` of objects with
``r_m`` / ``span_m`` / ``n_points``, ``plateau_start_r_m``, ``plateau_end_r_m``,
``width_m``, ``reason``). The width taken is the plateau's START (the ball just encloses
the object); the end is where the table or a neighbour creeps in and is only marked.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

_OK = "#2b8a3e"
_BAD = "#c92a2a"
_END = "#e8590c"


def _get(obj: Any, name: str, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def scan_arrays(result: Any) -> dict:
    """The plain arguments of plot_width_scan from a WidthResult-like object (or dict)."""
    rows = list(_get(result, "rows", None) or [])
    r = np.array([float(_get(row, "r_m")) for row in rows], dtype=np.float64)
    span = np.array([np.nan if _get(row, "span_m") is None else float(_get(row, "span_m")) for row in rows],
                    dtype=np.float64)
    n = [_get(row, "n_points") for row in rows]
    return dict(r_m=r, span_m=span, plateau_start_r_m=_get(result, "plateau_start_r_m"),
                plateau_end_r_m=_get(result, "plateau_end_r_m"), width_m=_get(result, "width_m"),
                reason=str(_get(result, "reason", "") or ""),
                n_points=None if any(v is None for v in n) else np.array(n, dtype=np.int64))


def draw_width_scan(ax, r_m, span_m, plateau_start_r_m, plateau_end_r_m, width_m, reason,
                    title: str = "", n_points=None, tol: float | None = 0.05) -> None:
    """Draw one s(r) panel on a matplotlib Axes (units on the plot: mm)."""
    r = np.asarray(r_m, dtype=np.float64).reshape(-1) * 1e3
    s = np.array([np.nan if v is None else float(v) for v in np.asarray(span_m, dtype=object).reshape(-1)],
                 dtype=np.float64) * 1e3
    ok = width_m is not None
    valid = np.isfinite(s)
    if np.any(valid):
        ax.plot(r[valid], s[valid], "-", color="0.35", lw=1.3, zorder=3)
        ax.plot(r[valid], s[valid], "o", ms=4.5, color="0.25", zorder=4)
    ymax = float(np.nanmax(s)) if np.any(valid) else 10.0
    ymax = max(ymax, (width_m or 0) * 1e3, 1.0) * 1.15
    if np.any(~valid):  # rows with too few points sit on the axis as crosses
        ax.plot(r[~valid], np.zeros(np.count_nonzero(~valid)), "x", color="0.55", ms=6, mew=1.5, zorder=4,
                clip_on=False, label="too few points")
    if plateau_start_r_m is not None and plateau_end_r_m is not None:
        r0, r1 = plateau_start_r_m * 1e3, plateau_end_r_m * 1e3
        ax.axvspan(r0, r1, color=_OK if ok else "0.6", alpha=0.12, zorder=1, lw=0)
    if plateau_end_r_m is not None:
        r1 = plateau_end_r_m * 1e3
        ax.axvline(r1, color=_END, ls="--", lw=1.3, zorder=2)
        ax.text(r1, ymax * 0.80, "plateau end ", color=_END, fontsize=7, va="top", ha="right", zorder=6,
                bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.8))
    if plateau_start_r_m is not None:
        r0 = plateau_start_r_m * 1e3
        ax.axvline(r0, color=_OK if ok else "0.4", ls="-", lw=1.6, zorder=2)
        i = int(np.argmin(np.abs(r - r0))) if r.size else None
        if i is not None and valid[i]:
            ax.plot([r[i]], [s[i]], "o", ms=9, mfc="none", mec=_OK if ok else "0.3", mew=2, zorder=5)
            if tol is not None:
                ax.axhspan(s[i], s[i] * (1 + tol), color=_OK if ok else "0.6", alpha=0.10, zorder=0, lw=0)
        ax.text(r0, ymax * 0.97, " plateau start (taken)", color=_OK if ok else "0.3", fontsize=7, va="top",
                ha="left", zorder=6, bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.8))
    if ok:
        w = width_m * 1e3
        ax.axhline(w, color=_OK, ls=":", lw=1.2, zorder=2)
        ax.text(0.97, 0.5 * w / ymax, f"width = s(r*) = {w:.1f} mm", transform=ax.transAxes, ha="right",
                va="center", fontsize=10, fontweight="bold", color=_OK, zorder=7,
                bbox=dict(boxstyle="round,pad=0.3", fc="white", ec=_OK, alpha=0.9))
    else:
        msg = "\n".join(textwrap.wrap(f"REJECTED: {reason or 'no width'}", 40))
        ax.text(0.03, 0.97, msg, transform=ax.transAxes, ha="left", va="top", fontsize=8.5, color=_BAD,
                zorder=7, bbox=dict(boxstyle="round,pad=0.4", fc="white", ec=_BAD, alpha=0.92))
        for sp in ax.spines.values():
            sp.set_edgecolor(_BAD)
            sp.set_linewidth(1.5)
    if n_points is not None and len(n_points) == r.size and r.size:
        for ri, ni in zip(r, n_points):  # point counts along the bottom, small
            ax.text(ri, ymax * 0.015, f"{int(ni)}", fontsize=5.5, color="0.5", ha="center", va="bottom",
                    rotation=90, zorder=1)
    if r.size:
        step = float(np.median(np.diff(r))) if r.size > 1 else 5.0
        ax.set_xlim(r.min() - step / 2, r.max() + step / 2)
    else:
        ax.set_xlim(12.5, 82.5)
    ax.set_ylim(0, ymax)
    ax.set_xlabel("ball radius r (mm)", fontsize=8)
    ax.set_ylabel("spread s(r) along closing axis (mm)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, alpha=0.25, lw=0.5)
    if title:
        ax.set_title(title, fontsize=9, color="black" if ok else _BAD)


def _save(fig, path) -> str:
    path = str(path)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=fig.dpi, format="png")
    return path


def _figure(w_px: int, h_px: int, dpi: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w_px / dpi, h_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def plot_width_scan(r_m, span_m, plateau_start_r_m, plateau_end_r_m, width_m, reason, path,
                    title: str = "width scan", *, n_points=None, tol: float | None = 0.05,
                    size_px: tuple[int, int] = (800, 520), dpi: int = 100) -> str:
    """One PNG of s(r): spans in metres (None/NaN = too few points), r in metres.

    Marks the plateau start (the width taken) and end, annotates the chosen width, or the
    reason when ``width_m`` is None. ``tol`` (relative) shades the plateau's tolerance band
    above s(start); None leaves it out. Returns the path; the image is ``size_px`` pixels.
    """
    fig = _figure(*size_px, dpi)
    ax = fig.add_axes((0.1, 0.11, 0.86, 0.80))
    draw_width_scan(ax, r_m, span_m, plateau_start_r_m, plateau_end_r_m, width_m, reason, title=title,
                    n_points=n_points, tol=tol)
    return _save(fig, path)


def plot_width_scan_result(result, path, title: str = "width scan", **kw) -> str:
    """plot_width_scan from a WidthResult-like object (duck-typed on its attribute names)."""
    return plot_width_scan(**scan_arrays(result), path=path, title=title, **kw)


def plot_width_scans(results: Sequence[Any], path, labels: Sequence[str] | None = None,
                     title: str = "width scan per screened candidate", *, ncols: int | None = None,
                     tol: float | None = 0.05, panel_px: tuple[int, int] = (520, 380), dpi: int = 100) -> str:
    """One PNG with one s(r) panel per screened candidate (WidthResult-like objects).

    ``labels`` names the panels (default "candidate #i"); a rejected candidate's panel is
    outlined red and shows its reason. The image is ncols * panel_px[0] wide and
    nrows * panel_px[1] + a title band high.
    """
    results = list(results)
    n = max(len(results), 1)
    ncols = ncols or min(n, 3)
    nrows = math.ceil(n / ncols)
    title_px = 70
    w_px, h_px = ncols * panel_px[0], nrows * panel_px[1] + title_px
    fig = _figure(w_px, h_px, dpi)
    if not results:
        fig.text(0.5, 0.5, "no candidates were screened", ha="center", va="center", fontsize=12)
    n_ok = sum(_get(r, "width_m") is not None for r in results)
    fig.suptitle(f"{title}  ({n_ok} of {len(results)} with a width)", fontsize=12,
                 y=1 - 0.35 * title_px / h_px)
    fig.text(0.5, 1 - 0.75 * title_px / h_px, "dots: s(r) per radius (x: too few points; small grey numbers: "
             "points in the slab); ring + solid line: plateau start r*, the width taken; dashed: plateau end; "
             "shaded band: +tolerance above s(r*)", ha="center", fontsize=7.5, color="0.35")
    gs = fig.add_gridspec(nrows, ncols, left=0.1 / ncols, right=0.985, bottom=0.12 / nrows,
                          top=1 - (title_px + 22) / h_px, hspace=0.38, wspace=0.25)
    for i, res in enumerate(results):
        ax = fig.add_subplot(gs[i // ncols, i % ncols])
        label = labels[i] if labels is not None and i < len(labels) else f"candidate #{i}"
        draw_width_scan(ax, title=label, tol=tol, **scan_arrays(res))
    return _save(fig, path)
