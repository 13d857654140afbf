"""Ground, feet and jitter kernels against float64 NumPy references, and the PhysDiff / skate figures on clips with
known answers."""

import itertools

import numpy as np
import pytest

from warpclean import HUMANOID, quat
from warpclean.analysis.artifacts import analyze, inner_frames, stance_runs
from warpclean.clip import CharacterMotion, Clip, identity_rotations

FOOT_DROP = 0.881416  # m: pelvis height at which the rest pose's foot boxes touch z = 0 (0.421546 + 0.40987 + 0.05)


def fk_ref(m: CharacterMotion):
    ch = m.character
    pos, rot = np.zeros((m.frames, ch.body_count, 3)), np.zeros((m.frames, ch.body_count, 4))
    pos[:, 0], rot[:, 0] = m.root_pos_w, quat.normalize(m.root_rot_w)
    for b in range(1, ch.body_count):
        p = ch.parents[b]
        pos[:, b] = pos[:, p] + quat.rotate(rot[:, p], ch.offsets[b])
        rot[:, b] = quat.mul(rot[:, p], m.joint_rot_b[:, b])
    return pos, rot


def lowest_ref(pos, rot, bodies=None):
    """Lowest collision point [T] over the shapes of `bodies` (all when None); boxes by their 8 corners."""
    low = np.full(pos.shape[0], np.inf)
    for b, shape in HUMANOID.shapes:
        if bodies is not None and b not in bodies:
            continue
        if shape.kind == "box":
            corners = np.array(list(itertools.product(*[(-h, h) for h in shape.half_extents]))) + shape.p0
            z = (pos[:, b, None] + quat.rotate(rot[:, b, None], corners))[..., 2].min(1)
        else:
            p0, p1, r = shape.capsule_fit()
            z = np.minimum(pos[:, b, 2] + quat.rotate(rot[:, b], p0)[:, 2],
                           pos[:, b, 2] + quat.rotate(rot[:, b], p1)[:, 2]) - r
        low = np.minimum(low, z)
    return low


def random_motion(rng, name, t):
    nb = HUMANOID.body_count
    root = np.cumsum(rng.normal(scale=0.02, size=(t, 3)), 0) + [0.0, 0.0, 0.9]
    return CharacterMotion(name, root, quat.normalize(rng.normal(size=(t, 4))),
                           quat.from_rotvec(rng.normal(scale=0.8, size=(t, nb, 3))))


def still_motion(name, t, root_z=FOOT_DROP, velocity=(0.0, 0.0, 0.0), fps=30.0):
    root = np.zeros((t, 3))
    root[:, 2] = root_z
    root += np.arange(t)[:, None] / fps * np.asarray(velocity)
    return CharacterMotion(name, root, quat.identity((t,)), identity_rotations(t, HUMANOID.body_count))


def test_ground_feet_jitter_match_reference(device):
    rng = np.random.default_rng(123)
    t, fps = 80, 30.0
    clip = Clip(fps, [random_motion(rng, "a", t), random_motion(rng, "b", t)])
    rep = analyze(clip, device)
    feet = [HUMANOID.body_index(n) for n in HUMANOID.foot_bodies]
    for c, m in enumerate(clip.characters):
        pos, rot = fk_ref(m)
        np.testing.assert_allclose(rep.lowest_point_m[:, c], lowest_ref(pos, rot), atol=2e-5)
        for k, b in enumerate(feet):
            f = 2 * c + k
            assert rep.foot_names[f] == (m.name, HUMANOID.foot_bodies[k])
            np.testing.assert_allclose(rep.foot_lowest_m[:, f], lowest_ref(pos, rot, {b}), atol=2e-5)
            speed = np.linalg.norm(np.gradient(pos[:, b, :2], axis=0), axis=1) * fps
            np.testing.assert_allclose(rep.foot_speed_m_s[:, f], speed, atol=5e-4)
        jit = np.linalg.norm(pos[2:] - 2 * pos[1:-1] + pos[:-2], axis=-1).mean(1) * fps**2
        np.testing.assert_allclose(rep.jitter_m_s2[:, c], jit, rtol=1e-4, atol=1e-2)
    np.testing.assert_allclose(rep.root_height_m, np.stack([m.root_pos_w[:, 2] for m in clip.characters], 1))


def test_rest_pose_touches_ground(device):
    rep = analyze(Clip(30.0, [still_motion("a", 10)]), device)
    np.testing.assert_allclose(rep.lowest_point_m, 0.0, atol=2e-6)
    np.testing.assert_allclose(rep.foot_lowest_m, 0.0, atol=2e-6)
    assert rep.summary.ground_penetration_mm == 0.0 and rep.summary.floating_mm == 0.0


def test_floating_and_ground_penetration_are_physdiff(device):
    up = analyze(Clip(30.0, [still_motion("a", 30, FOOT_DROP + 0.05)]), device).summary
    assert up.floating_mm == pytest.approx(45.0, abs=0.05)  # 50 mm minus PhysDiff's 5 mm tolerance
    assert up.ground_penetration_mm == 0.0
    assert up.foot_skate_m_s is None  # 5 cm up: no stance at all
    down = analyze(Clip(30.0, [still_motion("a", 30, FOOT_DROP - 0.02)]), device).summary
    assert down.ground_penetration_mm == pytest.approx(15.0, abs=0.05)
    assert down.floating_mm == 0.0


def test_dragged_foot_skates_and_planted_foot_does_not(device):
    dragged = analyze(Clip(30.0, [still_motion("a", 60, velocity=(0.5, 0.0, 0.0))]), device)
    assert dragged.foot_stance.all()
    assert dragged.summary.foot_skate_m_s == pytest.approx(0.5, abs=1e-3)
    assert dragged.summary.foot_skate_ratio == 1.0
    planted = analyze(Clip(30.0, [still_motion("a", 60)]), device).summary
    assert planted.foot_skate_m_s == pytest.approx(0.0, abs=1e-4)
    assert planted.foot_skate_ratio == 0.0


def test_lifted_foot_is_not_in_stance(device):
    m = still_motion("a", 60, velocity=(0.3, 0.0, 0.0))
    knee = HUMANOID.body_index("left_shin")
    m.joint_rot_b[20:40, knee] = quat.from_axis_angle([0.0, 1.0, 0.0], 1.2)  # left foot up for frames 20..39
    rep = analyze(Clip(30.0, [m]), device)
    right, left = 0, 1
    assert rep.foot_stance[:, right].all()
    assert not rep.foot_stance[20:40, left].any() and rep.foot_stance[:20, left].all()
    assert (rep.foot_lowest_m[20:40, left] > 0.1).all()
    # skate is measured on the inner 60% of each stance only
    assert rep.foot_skate_frames[:, left].sum() == 12 + 12 and rep.summary.foot_skate_m_s == pytest.approx(0.3,
                                                                                                          abs=1e-3)


def test_stance_runs_and_inner_frames():
    fps = 30.0  # 0.15 s = 4.5 frames: runs of 5 frames count, 4 do not
    low = np.full(40, 0.1)
    low[2:6] = 0.0  # 4 frames
    low[10:15] = 0.02  # 5 frames, below 2.5 cm
    low[20:30] = 0.0  # 10 frames
    low[25] = 0.03  # ... broken in two runs of 5 and 4
    runs = stance_runs(low, fps, 0.025, 0.15)
    assert runs == [(10, 15), (20, 25)]
    mask = inner_frames([(0, 10), (20, 25)], 30, 0.2)
    assert np.flatnonzero(mask).tolist() == [2, 3, 4, 5, 6, 7, 21, 22, 23]


def test_constant_acceleration_jitter(device):
    t, fps, acc = 40, 60.0, 2.0
    m = still_motion("a", t, root_z=1.0)
    time = np.arange(t) / fps
    m.root_pos_w[:, 0] = 0.5 * acc * time**2  # every body moves with the root: |second difference| * fps^2 = 2
    rep = analyze(Clip(fps, [m]), device)
    np.testing.assert_allclose(rep.jitter_m_s2, acc, rtol=2e-3)
    assert rep.summary.jitter_m_s2 == pytest.approx(acc, rel=2e-3)
