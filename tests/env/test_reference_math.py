"""Host reference maths: resampling, joint coordinates with branch continuity, finite-difference velocities."""

import numpy as np
import pytest

from warpclean import HUMANOID, quat
from warpclean.clip import CharacterMotion, Clip, identity_rotations
from warpclean.env.layout import JointLayout
from warpclean.env.reference_math import (body_com_offsets, body_velocities, coord_velocities, joint_coords,
                                          reference_arrays, stack_references)
from warpclean.retime import resample

LAYOUT = JointLayout.from_character(HUMANOID)
B, Q = HUMANOID.body_count, LAYOUT.num_coords
RIGHT_HIP = LAYOUT.names.index("right_hip")
RIGHT_KNEE = LAYOUT.names.index("right_knee")
Z = np.array([0.0, 0.0, 1.0])


def smooth_clip(fps: float, seconds: float) -> tuple[Clip, np.ndarray]:
    """Root on a smooth curve turning at a constant 0.7 rad/s; the right hip flexing sinusoidally."""
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    root_pos = np.stack([np.sin(t), np.cos(2 * t), 0.9 + 0.1 * t], -1)
    root_rot = quat.from_axis_angle(np.broadcast_to(Z, (len(t), 3)), 0.7 * t)
    joints = identity_rotations(len(t), B)
    hip = np.stack([0.2 * np.sin(t), -1.0 + 0.8 * np.sin(1.5 * t), 0.1 * np.cos(t)], -1)
    joints[:, LAYOUT.joint_body[RIGHT_HIP]] = quat.from_euler(hip)
    motion = CharacterMotion("a", root_pos, root_rot, joints)
    return Clip(fps, [motion]).validate(), t


@pytest.mark.parametrize("fps_out", [30.0, 45.0])
def test_resample_matches_analytic_values(fps_out):
    clip, _ = smooth_clip(120.0, 2.0)
    out = resample(clip, fps_out).validate()
    n = int(np.floor(2.0 * fps_out + 1e-9)) + 1
    assert out.fps == fps_out and out.frames == n
    t = np.arange(n) / fps_out
    c = out.characters[0]
    # linear interpolation of a smooth curve between samples 1/120 s apart: error <= h^2/8 max|f''| ~ 4e-5 m
    np.testing.assert_allclose(c.root_pos_w, np.stack([np.sin(t), np.cos(2 * t), 0.9 + 0.1 * t], -1), atol=5e-5)
    # a constant-rate rotation is exactly what SLERP interpolates
    want_rot = quat.from_axis_angle(np.broadcast_to(Z, (n, 3)), 0.7 * t)
    np.testing.assert_allclose(np.abs(np.sum(c.root_rot_w * want_rot, -1)), 1.0, atol=1e-12)
    hip = np.stack([0.2 * np.sin(t), -1.0 + 0.8 * np.sin(1.5 * t), 0.1 * np.cos(t)], -1)
    got = quat.from_euler(quat.to_euler_xyz(c.joint_rot_b[:, LAYOUT.joint_body[RIGHT_HIP]]))
    ang = quat.angle(quat.mul(quat.conj(got), quat.from_euler(hip)))
    assert ang.max() < 1e-4  # rad: SLERP between samples of a slowly turning joint


def test_coordinate_velocities_of_constant_rate_rotation():
    fps, n = 30.0, 40
    t = np.arange(n) / fps
    rate = np.array([0.5, -1.2, 0.8])  # rad/s on X, Y, Z of the right hip
    joints = identity_rotations(n, B)
    joints[:, LAYOUT.joint_body[RIGHT_HIP]] = quat.from_euler(rate * t[:, None] + [0.1, -0.3, 0.2])
    knee_rate = 2.0
    joints[:, LAYOUT.joint_body[RIGHT_KNEE]] = quat.from_axis_angle(
        np.broadcast_to(LAYOUT.axis[RIGHT_KNEE], (n, 3)), 0.1 + knee_rate * t)
    spin = 1.3  # rad/s of the root about Z
    motion = CharacterMotion("a", np.zeros((n, 3)), quat.from_axis_angle(np.broadcast_to(Z, (n, 3)), spin * t), joints)
    q = joint_coords(motion, LAYOUT)
    qd = coord_velocities(q, fps)
    s = LAYOUT.coord_start[RIGHT_HIP]
    np.testing.assert_allclose(qd[:, s:s + 3], np.broadcast_to(rate, (n, 3)), atol=1e-9)
    np.testing.assert_allclose(qd[:, LAYOUT.coord_start[RIGHT_KNEE]], knee_rate, atol=1e-9)
    others = np.setdiff1d(np.arange(Q), np.r_[s:s + 3, LAYOUT.coord_start[RIGHT_KNEE]])
    np.testing.assert_allclose(qd[:, others], 0.0, atol=1e-12)
    # the root body turns at `spin` about world Z, and so does every body fixed to it
    ref = reference_arrays(motion, fps, LAYOUT)
    np.testing.assert_allclose(ref.root_ang_vel_w, np.broadcast_to(spin * Z, (n, 3)), atol=1e-9)
    np.testing.assert_allclose(ref.body_ang_vel_w[:, HUMANOID.body_index("head")], ref.root_ang_vel_w, atol=1e-5)


def test_euler_coords_continuous_through_hip_flexion_past_90():
    fps = 30.0
    t = np.arange(90) / fps
    # hip Y from 0 to -130 degrees and back (past -90: the non-principal Euler branch), small X and Z
    hip = np.stack([0.15 * np.sin(2 * t), np.radians(-130.0) * np.sin(np.pi * t / 3.0), 0.1 * np.sin(t)], -1)
    joints = identity_rotations(len(t), B)
    joints[:, LAYOUT.joint_body[RIGHT_HIP]] = quat.from_euler(hip)
    motion = CharacterMotion("a", np.zeros((len(t), 3)), quat.identity((len(t),)), joints)
    s = LAYOUT.coord_start[RIGHT_HIP]
    q = joint_coords(motion, LAYOUT)[:, s:s + 3]
    assert q[:, 1].min() < np.radians(-125.0)
    np.testing.assert_allclose(q, hip, atol=1e-7)
    assert np.abs(np.diff(q, axis=0)).max() < 0.2  # rad per frame: no 2 pi or branch jumps
    # the principal branch alone jumps by about pi in X and Z where the hip passes -90 degrees
    principal = quat.to_euler_xyz(joints[:, LAYOUT.joint_body[RIGHT_HIP]])
    assert np.abs(np.diff(principal[:, 0])).max() > 2.5


def test_revolute_angle_unwraps():
    n = 50
    angle = np.linspace(0.0, 4.0, n)  # past pi: the continuous angle, no wrap
    joints = identity_rotations(n, B)
    joints[:, LAYOUT.joint_body[RIGHT_KNEE]] = quat.from_axis_angle(
        np.broadcast_to(LAYOUT.axis[RIGHT_KNEE], (n, 3)), angle)
    motion = CharacterMotion("a", np.zeros((n, 3)), quat.identity((n,)), joints)
    np.testing.assert_allclose(joint_coords(motion, LAYOUT)[:, LAYOUT.coord_start[RIGHT_KNEE]], angle, atol=1e-9)


def test_com_velocity_of_a_spinning_root():
    """Newton's convention: linear velocity at the COM, v_com = v_origin + w x (R com_b)."""
    fps, n = 60.0, 30
    t = np.arange(n) / fps
    spin = 2.0
    rot = quat.from_axis_angle(np.broadcast_to([1.0, 0.0, 0.0], (n, 3)), spin * t)
    motion = CharacterMotion("a", np.zeros((n, 3)), rot, identity_rotations(n, B))
    com_b = body_com_offsets(HUMANOID)
    assert com_b[0, 2] > 0.1  # the pelvis COM sits above its origin (two spheres at z = 0.07 and 0.205)
    ref = reference_arrays(motion, fps, LAYOUT)
    want = np.cross(spin * np.array([1.0, 0.0, 0.0]), quat.rotate(rot, com_b[0]))
    # central differences of a circle: relative error (w dt)^2 / 6 ~ 2e-4
    np.testing.assert_allclose(ref.root_lin_vel_w[1:-1], want[1:-1], rtol=0, atol=5e-4 * np.abs(want).max())
    no_com = reference_arrays(motion, fps, LAYOUT, at_com=False)
    np.testing.assert_allclose(no_com.root_lin_vel_w, 0.0, atol=1e-12)


def test_body_velocities_of_a_straight_line():
    fps, n = 30.0, 12
    pos = np.zeros((n, 2, 3))
    pos[:, 1] = np.arange(n)[:, None] / fps * np.array([0.3, -1.0, 2.0])
    lin, ang = body_velocities(pos, quat.identity((n, 2)), fps)
    np.testing.assert_allclose(lin[:, 1], np.broadcast_to([0.3, -1.0, 2.0], (n, 3)), atol=1e-12)
    np.testing.assert_allclose(lin[:, 0], 0.0)
    np.testing.assert_allclose(ang, 0.0, atol=1e-12)


def test_reference_arrays_shapes_and_stacking():
    clip, _ = smooth_clip(30.0, 1.0)
    ref = reference_arrays(clip.characters[0], clip.fps, LAYOUT)
    f = clip.frames
    assert ref.q.shape == ref.qd.shape == (f, Q)
    assert ref.body_pos_w.shape == ref.body_lin_vel_w.shape == ref.body_ang_vel_w.shape == (f, B, 3)
    assert ref.body_rot_w.shape == (f, B, 4) and ref.root_rot_w.shape == (f, 4)
    np.testing.assert_allclose(ref.body_pos_w[:, 0], clip.characters[0].root_pos_w)
    both = stack_references([ref, ref])
    assert both.frames == 2 * f
    np.testing.assert_array_equal(both.q[f:], ref.q)


def test_edit_feedforward_is_the_edits_rate_times_the_drives_lag():
    """`edit_feedforward`: (kd / kp) times the rate of (q - base) over each control step, per character, 0 at the
    last frame, the difference taken across the +-pi seam; no edit, no offset."""
    from warpclean.env.reference import edit_feedforward

    rng = np.random.default_rng(3)
    m, f, q, hz = 2, 7, 5, 30.0
    base = rng.uniform(-3.0, 3.0, size=(m * f, q))
    edit = np.cumsum(rng.normal(scale=0.05, size=(m, f, q)), axis=1).reshape(m * f, q)
    edited = np.mod(base + edit + np.pi, 2 * np.pi) - np.pi  # wrapped where base + edit crosses the seam
    lag = rng.uniform(0.05, 0.2, size=q)
    got = edit_feedforward(edited, base, lag, hz, f).reshape(m, f, q)
    e = edit.reshape(m, f, q)
    np.testing.assert_allclose(got[:, :-1], (e[:, 1:] - e[:, :-1]) * hz * lag, atol=1e-9)
    np.testing.assert_array_equal(got[:, -1], 0.0)
    np.testing.assert_array_equal(edit_feedforward(base, base, lag, hz, f), 0.0)


def test_velocity_feedforward_is_the_rate_times_the_drives_lag():
    """`velocity_feedforward`: (kd / kp) times the forward rate of q over each control step, per character (no rate
    across the seam between characters), 0 at each character's last frame, each step taken across the +-pi seam."""
    from warpclean.env.reference import velocity_feedforward

    rng = np.random.default_rng(5)
    m, f, q, hz = 3, 9, 4, 30.0
    unwrapped = rng.uniform(-3.0, 3.0, size=(m, 1, q)) + np.cumsum(rng.normal(scale=0.3, size=(m, f, q)), axis=1)
    wrapped = (np.mod(unwrapped + np.pi, 2 * np.pi) - np.pi).reshape(m * f, q)
    lag = rng.uniform(0.05, 0.2, size=q)
    got = velocity_feedforward(wrapped, lag, hz, f).reshape(m, f, q)
    expect = np.zeros((m, f, q))
    for c in range(m):
        for k in range(f - 1):
            expect[c, k] = (unwrapped[c, k + 1] - unwrapped[c, k]) * hz * lag
    np.testing.assert_allclose(got, expect, atol=1e-9)


def test_target_offsets_mix_the_references_velocity_and_an_edits():
    """`target_offsets`: gain g of the reference's own velocity plus (1 - g) of an edit's: g = 0 is the edit alone
    (or nothing without one), g = 1 the reference's whole velocity, edit or not."""
    from warpclean.env.reference import edit_feedforward, target_offsets, velocity_feedforward

    rng = np.random.default_rng(6)
    f, q, hz = 8, 3, 30.0
    base = rng.uniform(-1.0, 1.0, size=(f, q))
    keyed = base + np.cumsum(rng.normal(scale=0.1, size=(f, q)), axis=0)
    lag = np.full(q, 0.1)
    assert target_offsets(keyed, None, lag, hz, f, 0.0) is None
    np.testing.assert_allclose(target_offsets(keyed, base, lag, hz, f, 0.0), edit_feedforward(keyed, base, lag, hz, f))
    whole = velocity_feedforward(keyed, lag, hz, f)
    np.testing.assert_allclose(target_offsets(keyed, None, lag, hz, f, 1.0), whole)
    np.testing.assert_allclose(target_offsets(keyed, base, lag, hz, f, 1.0), whole)
    half = target_offsets(keyed, base, lag, hz, f, 0.5)
    np.testing.assert_allclose(half, 0.5 * whole + 0.5 * edit_feedforward(keyed, base, lag, hz, f), atol=1e-12)
