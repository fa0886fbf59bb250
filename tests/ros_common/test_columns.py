"""The column-at-a-time reductions equal numpy's (N, 3) reductions bit for bit."""

import numpy as np
import pytest

from ros_common.columns import column_max, column_min, finite_rows, row_norms, rows_in_box, zero_rows

RNG = np.random.default_rng(3)


def _cloud(dtype) -> np.ndarray:
    pts = RNG.normal(0.0, 0.7, (5000, 3)).astype(dtype)
    pts[RNG.integers(0, 5000, 300), RNG.integers(0, 3, 300)] = np.nan
    pts[RNG.integers(0, 5000, 50), RNG.integers(0, 3, 50)] = np.inf
    pts[RNG.integers(0, 5000, 400)] = 0.0
    pts[RNG.integers(0, 5000, 100), 1] = 0.0   # rows zero in one column only
    return pts


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_row_reductions_equal_numpys(dtype):
    pts = _cloud(dtype)
    np.testing.assert_array_equal(finite_rows(pts), np.isfinite(pts).all(axis=1))
    np.testing.assert_array_equal(zero_rows(pts), (pts == 0.0).all(axis=1))
    ok = finite_rows(pts)
    got, want = row_norms(pts[ok]), np.linalg.norm(pts[ok], axis=1)
    assert got.dtype == want.dtype
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64])
def test_column_extremes_equal_numpys(dtype):
    pts = (RNG.normal(0.0, 50.0, (3001, 3))).astype(dtype)
    for got, want in ((column_min(pts), pts.min(axis=0)), (column_max(pts), pts.max(axis=0))):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)


def test_a_flat_array_is_refused():
    with pytest.raises(ValueError, match="shape"):
        finite_rows(np.zeros(6))


def test_rows_in_a_box_equal_numpys_with_the_bounds_kept():
    pts = RNG.uniform(-1.0, 1.0, (4000, 3)).astype(np.float32)
    pts[:10] = [0.5, -0.25, 0.0]                     # on the box's faces
    lo, hi = np.array([-0.5, -0.25, -0.75], np.float32), np.array([0.5, 0.25, 0.0], np.float32)
    want = np.all((pts >= lo) & (pts <= hi), axis=1)
    assert want[:10].all()
    np.testing.assert_array_equal(rows_in_box(pts, lo, hi), want)
