"""Penetration kernels against a float64 NumPy reference: segment distances, shape segments, per-frame max."""

import numpy as np
import pytest
import warp as wp

from warpclean import HUMANOID, quat
from warpclean.analysis.artifacts import AnalysisConfig
from warpclean.sim.shapes import build_pairs, build_shape_table, penetration_per_frame
from warpclean.kernels import penetration as pen_k
from warpclean.kernels.pose_layout import pose_layout
from warpclean.kernels.shapes import shape_arrays

TOL = 2e-5  # m: float32 kernels vs float64 reference on coordinates of order 1 m


def segment_distance_ref(a0, a1, b0, b1):
    """Float64 distance between segments [..., 3] (Ericson's clamped closest points, robust for parallel and
    zero-length segments: each case below picks a point pair that is optimal for it)."""
    a0, a1, b0, b1 = (np.asarray(x, np.float64) for x in (a0, a1, b0, b1))
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    eps = 1e-18
    safe = lambda x: np.where(np.abs(x) > eps, x, 1.0)  # noqa: E731
    denom = a * e - b * b
    # general: s from the infinite lines (any s on parallel lines, 0), then t, then re-clamp s
    s = np.where(denom > 1e-14 * np.maximum(a * e, eps), np.clip((b * f - c * e) / safe(denom), 0, 1), 0.0)
    t = (b * s + f) / safe(e)
    s = np.where(t < 0, np.clip(-c / safe(a), 0, 1), np.where(t > 1, np.clip((b - c) / safe(a), 0, 1), s))
    t = np.clip(t, 0, 1)
    # a point vs a segment, a segment vs a point, two points
    pa, pb = a <= eps, e <= eps
    s = np.where(pa, 0.0, np.where(pb, np.clip(-c / safe(a), 0, 1), s))
    t = np.where(pa & ~pb, np.clip(f / safe(e), 0, 1), np.where(pb, 0.0, t))
    return np.linalg.norm((a0 + s[..., None] * d1) - (b0 + t[..., None] * d2), axis=-1)


def brute_force_distance(a0, a1, b0, b1, n=2001):
    s = np.linspace(0, 1, n)[:, None]
    pa, pb = a0 + s * (a1 - a0), b0 + s * (b1 - b0)
    # closest point on b for each sampled point of a, exactly
    d2 = b1 - b0
    e = max(d2 @ d2, 1e-30)
    t = np.clip((pa - b0) @ d2 / e, 0, 1)
    da = np.linalg.norm(pa - (b0 + t[:, None] * d2), axis=1).min()
    d1 = a1 - a0
    e = max(d1 @ d1, 1e-30)
    t = np.clip((pb - a0) @ d1 / e, 0, 1)
    db = np.linalg.norm(pb - (a0 + t[:, None] * d1), axis=1).min()
    return min(da, db)


def random_segments(rng, n):
    a0 = rng.uniform(-0.3, 0.3, (n, 3))
    a1 = a0 + rng.normal(size=(n, 3)) * rng.uniform(0, 0.4, (n, 1))
    b0 = rng.uniform(-0.3, 0.3, (n, 3))
    b1 = b0 + rng.normal(size=(n, 3)) * rng.uniform(0, 0.4, (n, 1))
    k = n // 5
    a1[:k] = a0[:k]  # points (spheres)
    b1[k:2 * k] = b0[k:2 * k]
    b1[2 * k:3 * k] = b0[2 * k:3 * k] + (a1 - a0)[2 * k:3 * k] * rng.uniform(-1.5, 1.5, (k, 1))  # parallel
    b1[3 * k:4 * k] = b0[3 * k:4 * k] + (a1 - a0)[3 * k:4 * k] + rng.normal(size=(k, 3)) * 1e-4  # near parallel
    return a0, a1, b0, b1


def run_pair_depths(a0, a1, ra, b0, b1, rb, device):
    """Depths by the kernels: shapes 2p, 2p+1 are pair p, on one frame."""
    n = len(a0)
    seg0 = np.stack([a0, b0], 1).reshape(1, 2 * n, 3)
    seg1 = np.stack([a1, b1], 1).reshape(1, 2 * n, 3)
    radius = np.stack([ra, rb], 1).reshape(-1)
    s0 = wp.array(seg0.astype(np.float32), dtype=wp.vec3, device=device)
    s1 = wp.array(seg1.astype(np.float32), dtype=wp.vec3, device=device)
    rad = wp.array(radius.astype(np.float32), dtype=float, device=device)
    pa = wp.array(np.arange(0, 2 * n, 2, dtype=np.int32), dtype=wp.int32, device=device)
    pb = wp.array(np.arange(1, 2 * n, 2, dtype=np.int32), dtype=wp.int32, device=device)
    out = wp.zeros((1, n), dtype=float, device=device)
    wp.launch(pen_k.pair_depths, dim=(1, n), inputs=[s0, s1, rad, pa, pb], outputs=[out], device=device)
    return out.numpy()[0].astype(np.float64)


def test_reference_matches_brute_force():
    rng = np.random.default_rng(123)
    a0, a1, b0, b1 = random_segments(rng, 100)
    ref = segment_distance_ref(a0, a1, b0, b1)
    brute = np.array([brute_force_distance(*x) for x in zip(a0, a1, b0, b1)])
    # sampling only ever overestimates, by at most (segment length / 2000)^2-ish
    assert np.all(ref <= brute + 1e-12)
    np.testing.assert_allclose(ref, brute, atol=1e-6)


def test_pair_depths_match_reference(device):
    rng = np.random.default_rng(123)
    n = 2000
    a0, a1, b0, b1 = random_segments(rng, n)
    ra, rb = rng.uniform(0, 0.3, n), rng.uniform(0, 0.3, n)
    got = run_pair_depths(a0, a1, ra, b0, b1, rb, device)
    ref = np.maximum(0.0, ra + rb - segment_distance_ref(a0, a1, b0, b1))
    assert (ref > 0).sum() > n // 4 and (ref == 0).sum() > n // 10  # both regimes exercised
    np.testing.assert_allclose(got, ref, atol=TOL)


@pytest.mark.parametrize("case, a0, a1, b0, b1, distance", [
    ("parallel, short one beside the middle", (-1, 0, 0), (1, 0, 0), (-0.1, 0.1, 0), (0.1, 0.1, 0), 0.1),
    ("parallel, end to end", (0, 0, 0), (1, 0, 0), (1.3, 0, 0), (2, 0, 0), 0.3),
    ("parallel, opposite directions", (0, 0, 0), (1, 0, 0), (0.8, 0.05, 0), (0.2, 0.05, 0), 0.05),
    ("crossed", (-1, 0, 0), (1, 0, 0), (0, -1, 0.2), (0, 1, 0.2), 0.2),
    ("crossed through", (-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), 0.0),
    ("skew, end regions", (0, 0, 0), (1, 0, 0), (2, 1, 0), (2, 2, 0), np.sqrt(2.0)),
    ("two points", (0, 0, 0), (0, 0, 0), (0.3, 0.4, 0), (0.3, 0.4, 0), 0.5),
    ("point beside a segment", (0, 0.25, 0), (0, 0.25, 0), (-1, 0, 0), (1, 0, 0), 0.25),
    ("segment beyond a point", (2, 0, 0), (3, 0, 0), (0, 0, 0), (0, 0, 0), 2.0),
])
def test_analytic_distances(device, case, a0, a1, b0, b1, distance):
    ra, rb = 0.3, 0.2
    arr = [np.array([x], float) for x in (a0, a1, b0, b1)]
    assert segment_distance_ref(*arr)[0] == pytest.approx(distance, abs=1e-12), case
    got = run_pair_depths(arr[0], arr[1], np.array([ra]), arr[2], arr[3], np.array([rb]), device)[0]
    assert got == pytest.approx(max(0.0, ra + rb - distance), abs=1e-6), case


def shapes_world_ref(shapes, pos, rot):
    """World segments [T, S, 3] of the shape table for one character's body poses [T, B, ...]."""
    p = pos[:, shapes.body]
    q = rot[:, shapes.body]
    return p + quat.rotate(q, shapes.p0_b), p + quat.rotate(q, shapes.p1_b)


def random_poses(rng, t, nb):
    pos = rng.uniform(-0.4, 0.4, (t, nb, 3))
    rot = quat.normalize(rng.normal(size=(t, nb, 4)))
    return pos, rot


def upload_one_character(pos, rot, device):
    t, nb = pos.shape[:2]
    p = wp.array(pos.reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device=device)
    q = wp.array(rot.reshape(-1, 4).astype(np.float32), dtype=wp.quat, device=device)
    return p, q, pose_layout([nb], t, device)


def test_shape_segments_match_reference(device):
    rng = np.random.default_rng(123)
    t, nb = 50, HUMANOID.body_count
    pos, rot = random_poses(rng, t, nb)
    shapes = build_shape_table([("a", HUMANOID)])
    p, q, layout = upload_one_character(pos, rot, device)
    s = shapes.char.size
    table = shape_arrays(shapes.char, shapes.body, shapes.kind, shapes.p0_b, shapes.p1_b, shapes.radius,
                         shapes.half_extents, shapes.char_shape_start, device)
    seg0, seg1 = wp.empty((t, s), dtype=wp.vec3, device=device), wp.empty((t, s), dtype=wp.vec3, device=device)
    wp.launch(pen_k.shape_segments_w, dim=(t, s), inputs=[p, q, layout, table],
              outputs=[seg0, seg1], device=device)
    ref0, ref1 = shapes_world_ref(shapes, pos, rot)
    np.testing.assert_allclose(seg0.numpy(), ref0, atol=TOL)
    np.testing.assert_allclose(seg1.numpy(), ref1, atol=TOL)


@pytest.mark.parametrize("mode", ["fused", "pairs"])
def test_per_frame_max_and_worst_pair_match_reference(device, mode):
    rng = np.random.default_rng(123)
    t, nb = 200, HUMANOID.body_count
    # random joint angles around the rest pose: a mix of penetrating and clear frames
    pos = np.repeat(HUMANOID.rest_positions[None], t, 0) + rng.normal(scale=0.08, size=(t, nb, 3))
    rot = quat.from_rotvec(rng.normal(scale=0.4, size=(t, nb, 3)))
    shapes = build_shape_table([("a", HUMANOID)])
    pairs = build_pairs([("a", HUMANOID)], AnalysisConfig().rest_overlap_m, device)
    ref0, ref1 = shapes_world_ref(shapes, pos, rot)
    depth = np.maximum(0.0, shapes.radius[pairs.a] + shapes.radius[pairs.b]
                       - segment_distance_ref(ref0[:, pairs.a], ref1[:, pairs.a], ref0[:, pairs.b], ref1[:, pairs.b]))
    seg0 = wp.array(ref0.astype(np.float32), dtype=wp.vec3, device=device)
    seg1 = wp.array(ref1.astype(np.float32), dtype=wp.vec3, device=device)
    radius = wp.array(shapes.radius.astype(np.float32), dtype=float, device=device)
    got, worst = penetration_per_frame(seg0, seg1, radius, pairs, t, mode, device)
    assert got.shape == (t, 1)
    np.testing.assert_allclose(got[:, 0], depth.max(1), atol=TOL)
    assert 20 < (depth.max(1) > 0).sum() < t  # both penetrating and clear frames
    # the worst pair is the reference's argmax (or ties with it within the tolerance); -1 where nothing touches
    w = worst[:, 0]
    assert np.all((w == -1) == (got[:, 0] == 0.0))
    hit = w >= 0
    np.testing.assert_allclose(depth[hit, w[hit]], depth[hit].max(1), atol=TOL)
