"""Reference low-pass: a straight path and a steady turn come through, joint noise is taken out, a revolute joint
stays about its axis, the cleanup refuses a bad width, and the config file turns it on."""

import numpy as np
import pytest

import warpclean
from warpclean import HUMANOID, quat
from warpclean.clip import CharacterMotion, Clip, identity_rotations
from warpclean.edit.smoothing import smooth_clip


def moving(t: int, fps: float) -> Clip:
    time = np.arange(t) / fps
    root = np.stack([0.8 * time, 0.1 * time, np.full(t, 0.9)], axis=1)  # a straight path at constant speed
    root_rot = quat.from_axis_angle(np.tile([0.0, 0.0, 1.0], (t, 1)), 0.5 * time)  # a steady turn
    joints = identity_rotations(t, HUMANOID.body_count)
    return Clip(fps, [CharacterMotion("a", root, root_rot, joints)])


def test_a_straight_path_and_a_steady_turn_come_through():
    clip = moving(90, 30.0)
    out = smooth_clip(clip, 0.1)
    m0, m1 = clip.characters[0], out.characters[0]
    # the ends are point-reflected: a straight path comes through to its first and last frames, speed and all (an
    # episode from frame 0 starts at the clip's own speed), and a steady turn to second order
    np.testing.assert_allclose(m1.root_pos_w, m0.root_pos_w, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(m1.root_rot_w * m0.root_rot_w, axis=1)), 1.0, atol=1e-6)
    assert smooth_clip(clip, 0.0).characters[0].root_pos_w is not m0.root_pos_w  # a copy, never the input


def test_joint_noise_is_taken_out_and_a_hinge_stays_a_hinge():
    rng = np.random.default_rng(3)
    clip = moving(120, 60.0)
    m = clip.characters[0]
    knee = HUMANOID.body_index("left_shin")
    axis = np.asarray(HUMANOID.bodies[knee].joint.axis, float)
    angle = 0.6 + 0.03 * rng.normal(size=m.frames)
    m.joint_rot_b[:, knee] = quat.from_axis_angle(np.tile(axis, (m.frames, 1)), angle)
    chest = HUMANOID.body_index("torso")
    m.joint_rot_b[:, chest] = quat.from_rotvec(0.03 * rng.normal(size=(m.frames, 3)))
    keep = m.joint_rot_b.copy()
    out = smooth_clip(clip, 0.1).characters[0]
    np.testing.assert_array_equal(m.joint_rot_b, keep)  # the input is left as it was
    spread_in = quat.angle(m.joint_rot_b[:, chest]).std()
    assert quat.angle(out.joint_rot_b[:, chest]).std() < 0.35 * spread_in
    rotvec = quat.to_rotvec(out.joint_rot_b[:, knee])
    np.testing.assert_allclose(np.cross(rotvec, axis), 0.0, atol=1e-9)  # still about the knee's axis
    assert np.abs(np.linalg.norm(rotvec, axis=1) - 0.6).std() < 0.4 * 0.03


def test_clean_refuses_a_negative_width(tmp_path):
    from warpclean.train.clean import clean
    from warpclean.train.config import CleanConfig

    with pytest.raises(warpclean.InputError, match="smooth_reference_s"):
        clean(moving(60, 30.0), CleanConfig(device="cpu", smooth_reference_s=-0.1), tmp_path / "run", quiet=True)
    assert not (tmp_path / "run").exists()  # refused before anything is written


def test_the_config_file_turns_it_on():
    from pathlib import Path

    from warpclean.train.config import CleanConfig, load_config

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "configs" / "ppo_smooth_reference.toml"
    assert load_config(path).smooth_reference_s == 0.1 and CleanConfig().smooth_reference_s == 0.0


def test_the_low_pass_matches_a_float64_reference_with_either_end():
    from warpclean.curves import gaussian_lowpass

    rng = np.random.default_rng(11)
    x, sigma = rng.standard_normal(40).cumsum(), 1.7
    r = int(np.ceil(3 * sigma))
    w = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    w /= w.sum()
    for keep_trend in (False, True):
        n = 2 * r + 1
        line_start = np.polyfit(np.arange(n), x[:n], 1) @ [0.0, 1.0]  # the fitted line at the first sample
        line_end = np.polyfit(np.arange(n), x[-n:], 1) @ [n - 1.0, 1.0]  # ... and at the last

        def at(i):  # x beyond its ends: mirrored, or point-reflected about the line fitted at that end
            if 0 <= i < x.size:
                return x[i]
            end, k = (0, -i) if i < 0 else (x.size - 1, i - (x.size - 1))
            inside = x[end + k if end == 0 else end - k]
            mirrored = x[end + k - 1 if end == 0 else end - k + 1]
            return 2 * (line_start if end == 0 else line_end) - inside if keep_trend else mirrored
        want = np.array([sum(w[j + r] * at(i + j) for j in range(-r, r + 1)) for i in range(x.size)])
        np.testing.assert_allclose(gaussian_lowpass(x, sigma, keep_trend), want, atol=1e-12)
