"""grasp_run.width_plot: s(r) panels as headless PNGs."""

import struct
from dataclasses import dataclass, field

import numpy as np

from grasp_harness.width_plot import plot_width_scan, plot_width_scan_result, plot_width_scans, scan_arrays


def png_size(path) -> tuple[int, int]:
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


@dataclass(frozen=True)
class Row:  # the attribute names of grasp_run.width_scan.WidthRow
    r_m: float
    n_points: int
    span_m: float | None


@dataclass(frozen=True)
class Result:  # ... and of WidthResult
    width_m: float | None
    reason: str
    rows: list = field(default_factory=list)
    plateau_start_r_m: float | None = None
    plateau_end_r_m: float | None = None


R = 0.015 + 0.005 * np.arange(14)
SPANS = [None, 0.031, 0.039, 0.0400, 0.0401, 0.0402, 0.0404, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.11]
OK = Result(0.040, "ok", [Row(r, 50 + i, s) for i, (r, s) in enumerate(zip(R, SPANS))], 0.030, 0.045)
BAD = Result(None, "no plateau in the width scan (the spread keeps growing)",
             [Row(r, 50, 0.02 + r) for r in R])
EMPTY = Result(None, "no cloud points within 80 mm of the contact point")


def test_scan_arrays_duck_types():
    a = scan_arrays(OK)
    assert np.allclose(a["r_m"], R) and np.isnan(a["span_m"][0]) and np.isclose(a["span_m"][3], 0.04)
    assert a["plateau_start_r_m"] == 0.030 and a["width_m"] == 0.040 and a["n_points"][0] == 50
    assert scan_arrays(EMPTY)["r_m"].size == 0


def test_plot_width_scan_size(tmp_path):
    out = plot_width_scan(R, SPANS, 0.030, 0.045, 0.040, "ok", tmp_path / "w.png", title="c0",
                          size_px=(600, 400))
    assert png_size(out) == (600, 400)
    assert png_size(plot_width_scan_result(BAD, tmp_path / "b.png")) == (800, 520)


def test_plot_width_scans_one_panel_each(tmp_path):
    out = plot_width_scans([OK, BAD, EMPTY, OK], tmp_path / "all.png", labels=["a", "b", "c"],
                           panel_px=(300, 200))
    assert png_size(out) == (3 * 300, 2 * 200 + 70)
    assert png_size(plot_width_scans([], tmp_path / "none.png", panel_px=(300, 200))) == (300, 270)
