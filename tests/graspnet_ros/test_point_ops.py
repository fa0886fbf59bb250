"""Point operators against literal transcriptions of the CUDA kernels on small inputs."""

import numpy as np
import pytest
import torch

from graspnet_ros.model import point_ops as po

f32 = np.float32


def fps_kernel_ref(pts: np.ndarray, m: int) -> list[int]:
    """furthest_point_sampling_kernel, thread by thread, with its tree reduction."""
    n = pts.shape[0]
    T = po._fps_block_size(n)
    temp = np.full(n, 1e10, f32)
    old, out = 0, [0]
    for _ in range(1, m):
        x1, y1, z1 = pts[old]
        dists = np.zeros(T, f32)
        di = np.zeros(T, np.int64)
        for t in range(T):
            best, besti = f32(-1), 0
            for k in range(t, n, T):
                x2, y2, z2 = pts[k]
                mag = x2 * x2 + y2 * y2 + z2 * z2
                if mag <= 1e-3:
                    continue
                d = (x2 - x1) * (x2 - x1) + (y2 - y1) * (y2 - y1) + (z2 - z1) * (z2 - z1)
                d2 = min(d, temp[k])
                temp[k] = d2
                if d2 > best:
                    best, besti = d2, k
            dists[t], di[t] = best, besti
        s = T // 2
        while s >= 1:
            for t in range(s):
                v1, v2 = dists[t], dists[t + s]
                i1, i2 = di[t], di[t + s]
                dists[t] = max(v1, v2)
                di[t] = i2 if v2 > v1 else i1
            s //= 2
        old = int(di[0])
        out.append(old)
    return out


def ball_ref(pts, ctr, radius, ns):
    r2 = f32(radius) * f32(radius)
    out = np.zeros((len(ctr), ns), np.int64)
    for j, c in enumerate(ctr):
        cnt = 0
        for k, p in enumerate(pts):
            if cnt >= ns:
                break
            d2 = (c[0] - p[0]) * (c[0] - p[0]) + (c[1] - p[1]) * (c[1] - p[1]) + (c[2] - p[2]) * (c[2] - p[2])
            if d2 < r2:
                if cnt == 0:
                    out[j, :] = k
                out[j, cnt] = k
                cnt += 1
    return out


def cyl_ref(pts, ctr, rot, radius, hmin, hmax, ns):
    r2 = f32(radius) * f32(radius)
    out = np.zeros((len(ctr), ns), np.int64)
    for j, c in enumerate(ctr):
        r = rot[j].reshape(9)
        cnt = 0
        for k, p in enumerate(pts):
            if cnt >= ns:
                break
            x, y, z = p[0] - c[0], p[1] - c[1], p[2] - c[2]
            xr = r[0] * x + r[3] * y + r[6] * z
            yr = r[1] * x + r[4] * y + r[7] * z
            zr = r[2] * x + r[5] * y + r[8] * z
            if yr * yr + zr * zr < r2 and xr > f32(hmin) and xr < f32(hmax):
                if cnt == 0:
                    out[j, :] = k
                out[j, cnt] = k
                cnt += 1
    return out


def test_fps_matches_kernel_random():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.3, 0.3, (300, 3)).astype(f32)
    got = po.furthest_point_sample(torch.from_numpy(pts)[None], 40)[0].tolist()
    assert got == fps_kernel_ref(pts, 40)


def test_fps_ties_follow_kernel_reduction():
    # integer grid: many exact distance ties; 600 points -> 512 threads
    rng = np.random.default_rng(1)
    pts = rng.integers(-3, 4, (600, 3)).astype(f32)
    got = po.furthest_point_sample(torch.from_numpy(pts)[None], 30)[0].tolist()
    assert got == fps_kernel_ref(pts, 30)


def test_fps_skips_near_origin_points_and_starts_at_zero():
    rng = np.random.default_rng(2)
    pts = rng.uniform(-0.2, 0.2, (200, 3)).astype(f32)
    pts[:50] *= 0.05  # |p|^2 <= 1e-3 for these
    small = (pts.astype(np.float64) ** 2).sum(1) <= 1e-3
    assert small[:50].all()
    got = po.furthest_point_sample(torch.from_numpy(pts)[None], 60)[0].numpy()
    assert got[0] == 0
    assert not small[got[1:]].any()
    assert got.tolist() == fps_kernel_ref(pts, 60)


def test_fps_of_fps_order_is_identity_and_batched():
    rng = np.random.default_rng(3)
    pts = torch.from_numpy(rng.uniform(-0.3, 0.3, (2, 700, 3)).astype(f32))
    idx = po.furthest_point_sample(pts, 128)
    sub = po.gather_points(pts, idx)
    again = po.furthest_point_sample(sub, 64)
    assert torch.equal(again, torch.arange(64).expand(2, 64))
    assert torch.equal(idx[1], po.furthest_point_sample(pts[1:2], 128)[0])


def _fps_clouds() -> dict[str, tuple[np.ndarray, int]]:
    rng = np.random.default_rng(4)
    from graspnet_ros.offline_test import synthetic_cube_cloud
    cube = synthetic_cube_cloud(0)
    near = rng.uniform(-0.4, 0.4, (4000, 3)).astype(f32)
    near[::3] *= 0.02                                   # a third of them skipped
    return {
        "camera cloud": (cube[rng.choice(len(cube), 20000, replace=False)].astype(f32), 2048),
        "grid with ties and duplicates": (rng.integers(-6, 7, (5000, 3)).astype(f32) * f32(0.01), 700),
        "skipped points": (near, 1500),
        "more samples than distinct points": (np.repeat(rng.uniform(-1, 1, (40, 3)).astype(f32), 5, 0), 120),
        "every point skipped": (rng.uniform(-0.01, 0.01, (300, 3)).astype(f32), 20),
    }


@pytest.mark.parametrize("name", list(_fps_clouds()))
def test_compiled_fps_picks_the_same_points_as_the_step_by_step_loop(name):
    pts, npoint = _fps_clouds()[name]
    assert np.array_equal(po._fps_compiled(pts, npoint), po._fps_numpy(pts, npoint))


def test_ball_query_first_hits_padding_and_empty():
    rng = np.random.default_rng(4)
    pts = rng.uniform(-0.1, 0.1, (400, 3)).astype(f32)
    ctr = np.concatenate([pts[:40], [[5.0, 5.0, 5.0]]]).astype(f32)  # last: no hit
    got = po.ball_query(0.03, 16, torch.from_numpy(pts)[None], torch.from_numpy(ctr)[None])[0].numpy()
    ref = ball_ref(pts, ctr, 0.03, 16)
    np.testing.assert_array_equal(got, ref)
    assert (got[-1] == 0).all()
    counts = [len(set(r)) for r in ref]
    assert min(counts) < 16  # some balls padded


def test_ball_query_tiled_path_matches_dense_reference():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-0.2, 0.2, (6000, 3)).astype(f32)
    ctr = pts[rng.choice(6000, 800, replace=False)]
    got = po.ball_query(0.04, 32, torch.from_numpy(pts)[None], torch.from_numpy(ctr)[None])[0].numpy()
    assert 800 * 6000 > po._BRUTE_FORCE_PAIRS  # exercises the Morton tiles
    d2 = ((ctr[:, None, 0] - pts[None, :, 0]) ** 2 + (ctr[:, None, 1] - pts[None, :, 1]) ** 2) + (
        ctr[:, None, 2] - pts[None, :, 2]) ** 2
    hit = d2 < f32(0.04) * f32(0.04)
    for j in range(len(ctr)):
        h = np.flatnonzero(hit[j])[:32]
        exp = np.full(32, h[0] if len(h) else 0)
        exp[: len(h)] = h
        np.testing.assert_array_equal(got[j], exp)


@pytest.mark.parametrize("radius,nsample,npoint", [(0.04, 64, 2048), (0.1, 32, 1024), (0.3, 16, 40)])
def test_compiled_ball_query_equals_the_numpy_loops_on_a_camera_cloud(radius, nsample, npoint):
    pts, _ = _fps_clouds()["camera cloud"]
    x = torch.from_numpy(pts)[None]
    ctr = po.gather_points(x, po.furthest_point_sample(x, npoint))
    ctr[0, -1] = torch.tensor([5.0, 5.0, 5.0])         # a centre with no hit
    got = po.ball_query(radius, nsample, x, ctr)
    with po.numpy_loops():
        assert torch.equal(got, po.ball_query(radius, nsample, x, ctr))
    assert (got[0, -1] == 0).all()


def test_cylinder_query_matches_kernel_for_all_depths():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(6)
    pts = rng.uniform(-0.08, 0.08, (350, 3)).astype(f32)
    ctr = pts[:25].copy()
    rot = Rotation.random(25, random_state=7).as_matrix().astype(f32)
    hmaxs = [0.01, 0.02, 0.03, 0.04]
    got = po.cylinder_query(0.05, -0.02, hmaxs, 24, torch.from_numpy(pts)[None], torch.from_numpy(ctr)[None],
                            torch.from_numpy(rot)[None])[0].numpy()
    for d, h in enumerate(hmaxs):
        np.testing.assert_array_equal(got[:, d], cyl_ref(pts, ctr, rot, 0.05, -0.02, h, 24))
    single = po.cylinder_query(0.05, -0.02, 0.02, 24, torch.from_numpy(pts)[None], torch.from_numpy(ctr)[None],
                               torch.from_numpy(rot)[None])[0].numpy()
    np.testing.assert_array_equal(single, got[:, 1])


def test_compiled_cylinder_query_equals_the_numpy_loops_on_a_camera_cloud():
    from scipy.spatial.transform import Rotation

    pts, _ = _fps_clouds()["camera cloud"]
    x = torch.from_numpy(pts)[None]
    ctr = po.gather_points(x, po.furthest_point_sample(x, 300))
    ctr[0, -1] = torch.tensor([5.0, 5.0, 5.0])         # a centre with no hit
    rot = torch.from_numpy(Rotation.random(300, random_state=7).as_matrix().astype(f32))[None]
    args = (0.05, -0.02, [0.01, 0.02, 0.03, 0.04], 64, x, ctr, rot)
    got = po.cylinder_query(*args)
    with po.numpy_loops():
        assert torch.equal(got, po.cylinder_query(*args))
    assert (got[0, -1] == 0).all() and got.shape == (1, 300, 4, 64)


def test_three_nn_and_interpolate():
    rng = np.random.default_rng(8)
    known = rng.uniform(-1, 1, (1, 60, 3)).astype(f32)
    known[0, 7] = known[0, 3]  # exact duplicate: tie goes to the lower index
    unknown = rng.uniform(-1, 1, (1, 90, 3)).astype(f32)
    unknown[0, 0] = known[0, 3]
    dist, idx = po.three_nn(torch.from_numpy(unknown), torch.from_numpy(known))
    d2 = ((unknown[0, :, None, 0] - known[0, None, :, 0]) ** 2 + (unknown[0, :, None, 1] - known[0, None, :, 1]) ** 2
          ) + (unknown[0, :, None, 2] - known[0, None, :, 2]) ** 2
    ref = np.argsort(d2, axis=1, kind="stable")[:, :3]
    np.testing.assert_array_equal(idx[0].numpy(), ref)
    np.testing.assert_allclose(dist[0].numpy(), np.sqrt(np.take_along_axis(d2, ref, 1)), rtol=1e-6)
    assert idx[0, 0].tolist()[:2] == [3, 7]
    feats = torch.from_numpy(rng.normal(size=(1, 5, 60)).astype(f32))
    w = torch.from_numpy(rng.uniform(size=(1, 90, 3)).astype(f32))
    out = po.three_interpolate(feats, idx, w)
    exp = sum(w[0, :, j][None] * feats[0][:, idx[0, :, j]] for j in range(3))
    torch.testing.assert_close(out[0], exp)


def test_group_points_layout():
    feats = torch.arange(2 * 3 * 10, dtype=torch.float32).reshape(2, 3, 10)
    idx = torch.tensor([[[0, 9], [4, 4]], [[1, 2], [3, 0]]])
    g = po.group_points(feats, idx)
    assert g.shape == (2, 3, 2, 2)
    assert g[1, 2, 0, 1] == feats[1, 2, 2]


@pytest.mark.parametrize("n", [1, 2, 3, 100, 511, 512, 513, 5000])
def test_fps_block_size(n):
    assert po._fps_block_size(n) == max(min(2 ** int(np.floor(np.log2(n))), 512), 1)


def test_accelerator_queries_equal_the_cpu_path():
    """The dense device path (run here on CPU tensors) returns the CPU path's indices."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(11)
    pts = rng.uniform(-0.1, 0.1, (2, 3000, 3)).astype(f32)
    ctr = np.concatenate([pts[:, :300], np.full((2, 1, 3), 5.0, f32)], axis=1)  # last: no hit
    P, C = torch.from_numpy(pts), torch.from_numpy(ctr)
    r2 = float(f32(0.02) * f32(0.02))
    np.testing.assert_array_equal(po._ball_query_device(r2, 64, P, C).numpy(),
                                  po.ball_query(0.02, 64, P, C).numpy())
    rot = torch.from_numpy(Rotation.random(2 * 301, random_state=12).as_matrix().astype(f32).reshape(2, 301, 3, 3))
    hmaxs = [0.01, 0.02, 0.03, 0.04]
    got = po._cylinder_query_device(float(f32(0.05) * f32(0.05)), float(f32(-0.02)), [float(f32(h)) for h in hmaxs],
                                    16, P, C, rot)
    np.testing.assert_array_equal(got.numpy(), po.cylinder_query(0.05, -0.02, hmaxs, 16, P, C, rot).numpy())
    # fewer points than slots: hits, then the first hit repeated
    few = po._ball_query_device(1.0, 8, P[:, :5], C[:, :3]).numpy()
    np.testing.assert_array_equal(few, po.ball_query(1.0, 8, P[:, :5], C[:, :3]).numpy())


@pytest.mark.parametrize("idx_shape", [(2, 50), (2, 40, 8), (1, 30, 3, 4)])
def test_gather_points_equals_torch_gather_and_its_gradient(idx_shape):
    g = torch.Generator().manual_seed(0)
    B, N, C = idx_shape[0], 64, 5
    xyz = torch.randn(B, N, C, generator=g, requires_grad=True)
    idx = torch.randint(0, N, idx_shape, generator=g)
    got = po.gather_points(xyz, idx)
    flat = idx.reshape(B, -1)
    want = torch.gather(xyz, 1, flat.unsqueeze(-1).expand(-1, -1, C)).reshape(*idx_shape, C)
    assert torch.equal(got, want)
    w = torch.randn(want.shape, generator=g)
    (grad_got,) = torch.autograd.grad((got * w).sum(), xyz)
    (grad_want,) = torch.autograd.grad((want * w).sum(), xyz)
    torch.testing.assert_close(grad_got, grad_want)
