"""Tiling a looping clip (`warpclean.edit.loop.loop_clip`): length, continuity at the seams, the cycles' own motion
kept."""

import numpy as np

from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.clip import CharacterMotion, Clip
from warpclean.edit.loop import loop_clip


def _cycle(frames=31, fps=30.0, turn_deg=20.0, seed=0) -> Clip:
    """One cycle of a made-up gait: the root walks forward at 1.2 m/s while turning by `turn_deg`, bobbing with the
    cycle; every joint swings with a random axis and phase. Its last pose is near, not equal to, its first (as in
    a real capture), so the seam blend has something to do."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / fps
    period = t[-1]
    yaw = np.radians(turn_deg) * t / period
    speed = 1.2
    xy = np.stack([np.cumsum(np.cos(yaw)) * speed / fps, np.cumsum(np.sin(yaw)) * speed / fps], 1)
    z = 0.85 + 0.02 * np.cos(2 * np.pi * t / period)
    root_pos = np.concatenate([xy, z[:, None]], 1)
    root_rot = quat.from_axis_angle(np.broadcast_to([0.0, 0.0, 1.0], (frames, 3)), yaw)
    b = HUMANOID.body_count
    axes = rng.normal(size=(b, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    phase = rng.uniform(0, 2 * np.pi, b)
    angle = 0.4 * np.sin(2 * np.pi * t[:, None] / period + phase) + 0.3 * t[:, None] / period  # drifts
    joint = quat.from_axis_angle(np.broadcast_to(axes, (frames, b, 3)), angle)
    joint[:, 0] = quat.identity((frames,))
    motion = CharacterMotion("Walker", root_pos, quat.normalize(root_rot), quat.normalize(joint))
    return Clip(fps=fps, characters=[motion], name="cycle", meta={"loop": "wrap"}).validate()


def _yaw(q):
    f = quat.rotate(q, np.array([1.0, 0.0, 0.0]))
    return np.arctan2(f[..., 1], f[..., 0])


def _angle(a, b):
    """Rotation angle between unit quaternions (any sign), radians."""
    return 2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0, 1))


def test_tiles_to_length_without_duplicate_seam_frames():
    src = _cycle()
    out = loop_clip(src, 4.0)
    cycles = out.meta["looped"]["cycles"]
    assert out.duration >= 4.0 and cycles == int(np.ceil((4.0 * 30 - 1) / 30))
    assert out.frames == cycles * (src.frames - 1) + 1  # each seam's duplicate frame dropped


def test_other_clips_come_back_as_they_are():
    src = _cycle()
    assert loop_clip(src, src.duration) is src  # long enough already
    src.meta["loop"] = "none"
    assert loop_clip(src, 10.0) is src  # not a looping clip: tiling it would invent motion


def test_seams_carry_the_root_on_without_a_jump():
    src = _cycle()
    out = loop_clip(src, 4.0)
    m, s = out.characters[0], src.characters[0]
    steps = np.linalg.norm(np.diff(m.root_pos_w[:, :2], axis=0), axis=1)
    src_steps = np.linalg.norm(np.diff(s.root_pos_w[:, :2], axis=0), axis=1)
    assert steps.max() <= src_steps.max() + 1e-6  # no teleport at any seam
    yaw_steps = np.abs(np.angle(np.exp(1j * np.diff(_yaw(m.root_rot_w)))))
    assert yaw_steps.max() <= np.abs(np.diff(_yaw(s.root_rot_w))).max() * 1.5 + 1e-6
    # the heading keeps turning: after k cycles the root has turned k times the cycle's turn
    t = src.frames - 1
    k = out.meta["looped"]["cycles"] - 1
    turned = np.angle(np.exp(1j * (_yaw(m.root_rot_w[k * t]) - _yaw(m.root_rot_w[0]))))
    assert np.isclose(turned, np.angle(np.exp(1j * k * np.radians(20.0))), atol=1e-6)


def test_each_cycle_keeps_the_source_motion_outside_the_seam_blend():
    src = _cycle()
    out = loop_clip(src, 4.0)
    m, s = out.characters[0], src.characters[0]
    t, blend = src.frames - 1, int(round(out.meta["looped"]["seam_blend_s"] * src.fps))
    for k in range(out.meta["looped"]["cycles"] - 1):
        inner = np.arange(0, t - blend)  # frames of cycle k before its seam blend starts
        assert _angle(m.joint_rot_b[k * t + inner], s.joint_rot_b[inner]).max() < 1e-5
        np.testing.assert_allclose(m.root_pos_w[k * t + inner, 2], s.root_pos_w[inner, 2], atol=1e-9)
        # the root path of the cycle is the source's, turned and moved as a whole
        rel = m.root_pos_w[k * t + inner, :2] - m.root_pos_w[k * t, :2]
        src_rel = s.root_pos_w[inner, :2] - s.root_pos_w[0, :2]
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), np.linalg.norm(src_rel, axis=1), atol=1e-9)
    # at each seam the blend has taken out most of the pose jump (last pose against first) that tiling makes
    jump = _angle(s.joint_rot_b[-1], s.joint_rot_b[0])  # [B]
    step = _angle(s.joint_rot_b[:-1], s.joint_rot_b[1:]).max(axis=0)  # [B]
    for k in range(1, out.meta["looped"]["cycles"]):
        seam = _angle(m.joint_rot_b[k * t - 1], m.joint_rot_b[k * t])
        assert np.all(seam[1:] <= step[1:] + 0.5 * jump[1:] + 1e-6)
