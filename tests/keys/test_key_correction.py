"""The keyed joints' PD target correction of a re-clean (`keys.key_correction`), against float64 NumPy."""

import json

import numpy as np
import pytest

from warpclean import quat
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.env.layout import JointLayout
from warpclean.keys import blend_keys, keyable_joints, keys_from_values
from warpclean.keys.key_correction import KeyCorrection

WINDOW_S = 0.4


@pytest.fixture(scope="module")
def keyed():
    clip = make_demo_clip(DemoConfig(seconds=1.5))
    layer = keys_from_values(clip, [(None, 12, "right_shoulder", (40.0, -20.0, 10.0)),
                                    (None, 16, "right_shoulder", (30.0, -10.0, 0.0)),  # windows overlap
                                    (None, 30, "right_shoulder", (10.0, 5.0, -30.0)),
                                    (None, 20, "left_knee", (50.0,))])
    return layer, blend_keys(clip, layer, WINDOW_S)


def played_off_the_keys(layer, keyed, rng, degrees=8.0):
    """The keyed clip with each keyed joint turned off its key by a random rotation of up to `degrees`."""
    played = keyed.copy()
    bodies = keyable_joints(layer.character)
    layout = JointLayout.from_character(layer.character)
    motion = played.characters[0]
    for joint, k in layer.keys[motion.name].items():
        j = layout.names.index(joint)
        for f in k.frames:
            if layout.coord_count[j] == 3:
                turn = quat.from_rotvec(rng.uniform(-1, 1, 3) * np.radians(degrees) / np.sqrt(3))
            else:
                turn = quat.from_axis_angle(layout.axis[j], rng.uniform(-1, 1) * np.radians(degrees))
            motion.joint_rot_b[f, bodies[joint]] = quat.mul(motion.joint_rot_b[f, bodies[joint]], turn)
    return played


def test_the_coordinate_error_turns_the_played_pose_into_the_key(keyed):
    """Played coordinates plus the error, composed as the PD target composes them (intrinsic XYZ Euler for a
    spherical joint, the angle about the axis for a revolute one), give the key rotation."""
    from warpclean.env.reference_math import euler_xyz_near

    layer, clip = keyed
    rng = np.random.default_rng(3)
    played = played_off_the_keys(layer, clip, rng)
    corr = KeyCorrection(layer, clip, WINDOW_S, gain=1.0, max_rad=np.pi)
    errors = corr.key_coord_errors(played)
    bodies = keyable_joints(layer.character)
    motion = played.characters[0]
    for (m, joint), err in errors.items():
        k = layer.keys[motion.name][joint]
        got = motion.joint_rot_b[k.frames, bodies[joint]]
        assert 0 < np.degrees(np.abs(err)).max() < 10  # the turn put in, in coordinates
        if err.shape[1] == 3:
            chart = corr.charts[(m, joint)]
            fixed = quat.from_euler(euler_xyz_near(got, chart) + err)
        else:
            axis = corr.layout.axis[corr.layout.names.index(joint)]
            fixed = quat.mul(got, quat.from_axis_angle(np.broadcast_to(axis, (len(k.frames), 3)), err[:, 0]))
        between = quat.angle(quat.mul(quat.conj(quat.normalize(k.rot_b)), quat.normalize(fixed)))
        np.testing.assert_allclose(between, 0.0, atol=1e-9)
    # a playback on its keys has nothing to correct
    for err in corr.key_coord_errors(clip).values():
        np.testing.assert_allclose(err, 0.0, atol=1e-9)


def test_updates_add_the_gain_times_the_error_within_the_bound(keyed):
    layer, clip = keyed
    played = played_off_the_keys(layer, clip, np.random.default_rng(5))
    corr = KeyCorrection(layer, clip, WINDOW_S, gain=0.5, max_rad=np.radians(6.0))
    err = corr.key_coord_errors(played)
    corr.update(played)
    corr.update(played)
    assert corr.updates == 2
    for key, e in err.items():
        np.testing.assert_allclose(corr.corrections[key], np.clip(e, -np.radians(6.0), np.radians(6.0)), atol=1e-12)


def test_offsets_spread_each_key_over_its_window(keyed):
    """Each key's correction weighs 1 at the key, 0.5 a quarter window away, 0 from half a window on (a raised
    cosine at the control rate), keys of one joint add up, other joints get nothing, and a tail past the clip's
    end carries no offset beyond the windows."""
    layer, clip = keyed
    corr = KeyCorrection(layer, clip, WINDOW_S, gain=1.0, max_rad=np.pi)
    rng = np.random.default_rng(7)
    for key in corr.corrections:
        corr.corrections[key] = rng.normal(size=corr.corrections[key].shape)
    hz, frames = 60.0, int(1.5 * 60) + 40  # twice the clip's 30 fps, with a tail
    off = corr.offsets(hz, frames)
    lay = corr.layout
    assert off.shape == (frames, lay.num_coords)
    t = np.arange(frames) / hz
    want = np.zeros_like(off)
    for (_, joint), c in corr.corrections.items():
        j = lay.names.index(joint)
        s, n = lay.coord_start[j], lay.coord_count[j]
        for f, ck in zip(layer.keys[clip.characters[0].name][joint].frames, c):
            d = np.abs(t - f / clip.fps)
            w = np.where(d < WINDOW_S / 2, 0.5 + 0.5 * np.cos(2 * np.pi * d / WINDOW_S), 0.0)
            want[:, s:s + n] += w[:, None] * ck
    np.testing.assert_allclose(off, want, atol=1e-12)
    knee = lay.names.index("left_knee")
    key_row = 40  # frame 20 at 30 fps is control frame 40 at 60 Hz
    assert off[key_row, lay.coord_start[knee]] == pytest.approx(corr.corrections[(0, "left_knee")][0, 0])
    quarter = key_row + int(WINDOW_S / 4 * hz)
    assert off[quarter, lay.coord_start[knee]] == pytest.approx(0.5 * corr.corrections[(0, "left_knee")][0, 0])
    keyed_cols = np.zeros(lay.num_coords, bool)
    for joint in ("right_shoulder", "left_knee"):
        j = lay.names.index(joint)
        keyed_cols[lay.coord_start[j]:lay.coord_start[j] + lay.coord_count[j]] = True
    assert not off[:, ~keyed_cols].any() and not off[int((30 / clip.fps + WINDOW_S / 2) * hz) + 1:].any()


def test_corrections_round_trip_through_json(keyed):
    layer, clip = keyed
    corr = KeyCorrection(layer, clip, WINDOW_S, gain=1.0, max_rad=np.pi)
    corr.update(played_off_the_keys(layer, clip, np.random.default_rng(9)))
    back = KeyCorrection(layer, clip, WINDOW_S, gain=1.0, max_rad=np.pi)
    back.restore(back.from_json(json.loads(json.dumps(corr.to_json()))))
    assert back.updates == 1
    for key, c in corr.corrections.items():
        np.testing.assert_allclose(back.corrections[key], c, atol=2e-6)  # saved in degrees to 4 decimals


def test_on_device_each_evaluation_keeps_its_corrections_and_a_resume_goes_back_to_its_checkpoint(keyed, tmp_path):
    """`KeyCorrectionOnDevice`: the offset array holds what it held plus the corrections; each evaluation's
    corrections are kept, the played-back evaluation gets its own back, and a run resumed from a checkpoint taken
    after evaluation 1 goes on from the corrections evaluation 1 had, not from those of evaluations made after it."""
    from types import SimpleNamespace

    import warp as wp

    from warpclean.keys.key_correction import KeyCorrectionOnDevice

    layer, clip = keyed
    hz, frames = 30.0, clip.frames
    lay = JointLayout.from_character(layer.character)
    base = np.random.default_rng(1).normal(size=(frames, lay.num_coords)) * 0.01

    def reference():
        return SimpleNamespace(num_characters=1, frames=frames, fps=hz, q=wp.zeros(1, device="cpu"),
                               target_offset=wp.array(base.astype(np.float32), dtype=float, device="cpu"))

    def correction():
        return KeyCorrection(layer, clip, WINDOW_S, gain=1.0, max_rad=np.pi)

    played = played_off_the_keys(layer, clip, np.random.default_rng(11))
    ref, corr = reference(), correction()
    on = KeyCorrectionOnDevice(corr, ref, tmp_path, resume=False)
    np.testing.assert_allclose(ref.target_offset.numpy(), base, atol=1e-7)
    on.after_playback(0, played)
    after_one = corr.snapshot()
    np.testing.assert_allclose(ref.target_offset.numpy(), base + corr.offsets(hz, frames), atol=1e-6)
    on.after_playback(1, played)
    on.after_playback(2, None)  # a playback that lost the clip (or passed) teaches nothing
    assert corr.updates == 2 and [h[1] for h in on.history] == [0, 1, 2]
    evaluations = [{"iteration": i} for i in range(3)]
    played_json = on.play_as(evaluations, evaluations[1])
    assert played_json["updates"] == 1 and corr.updates == 2  # the latest stay for a resume
    restored = correction()
    restored.restore(after_one)
    np.testing.assert_allclose(ref.target_offset.numpy(), base + restored.offsets(hz, frames), atol=1e-6)
    # resumed from a checkpoint with one evaluation: its second evaluation is index 1 again
    ref2, corr2 = reference(), correction()
    on2 = KeyCorrectionOnDevice(corr2, ref2, tmp_path, resume=True)
    assert corr2.updates == 2 and len(on2.history) == 3
    on2.after_playback(1, None)
    assert corr2.updates == 1 and len(on2.history) == 2
    for key, c in after_one[0].items():
        np.testing.assert_allclose(corr2.corrections[key], c, atol=2e-6)
    np.testing.assert_allclose(ref2.target_offset.numpy(), base + restored.offsets(hz, frames), atol=1e-5)
