"""Training past the clip's end (`TerminationCfg.tail_s`): the reference carried on at its last velocity, RSI and
the playback kept to the clip's own frames."""

import numpy as np
import pytest

from conftest import tiny_config
from warpclean import HUMANOID, quat
from warpclean.clip import CharacterMotion, Clip, Prop
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.env.reference import build_reference
from warpclean.retime import extend_past_end, resample
from warpclean.train.clean import clean

B = HUMANOID.body_count


def random_clip(frames=12, seed=5) -> Clip:
    rng = np.random.default_rng(seed)
    root_pos = np.cumsum(rng.normal(0.0, 0.05, (frames, 3)), axis=0) + [0.0, 0.0, 0.9]
    root_rot = quat.normalize(rng.normal(size=(frames, 4)) * 0.05 + [0.0, 0.0, 0.0, 1.0])
    joints = quat.normalize(rng.normal(size=(frames, B, 4)) * 0.2 + [0.0, 0.0, 0.0, 1.0])
    joints[:, 0] = [0.0, 0.0, 0.0, 1.0]
    joints[-1] *= -1.0  # a sign flip at the last frame: the same rotations, the other hemisphere
    ball = Prop("Ball", 0.11, 0.43, rng.normal(size=(frames, 3)), quat.normalize(rng.normal(size=(frames, 4))))
    return Clip(30.0, [CharacterMotion("a", root_pos, root_rot, joints)], props=[ball]).validate()


def _matrices(q):
    return quat.to_matrix(np.asarray(q, np.float64))


def test_extend_past_end_carries_every_track_on_at_its_last_velocity():
    clip, k = random_clip(), 5
    out = extend_past_end(clip, k).validate()
    assert out.frames == clip.frames + k and clip.frames == 12  # the input is not changed
    a, c = out.characters[0], clip.characters[0]
    t = c.root_pos_w.shape[0]
    np.testing.assert_array_equal(a.root_pos_w[:t], c.root_pos_w)  # the clip's own frames untouched
    np.testing.assert_array_equal(a.joint_rot_b[:t], c.joint_rot_b)
    np.testing.assert_array_equal(out.props[0].pos_w[:t], clip.props[0].pos_w)
    # float64 reference with rotation matrices: positions p_T-1 + n v; world turns R_step^n R_T-1 (R_step =
    # R_T-1 R_T-2^T), each joint's R_T-1 (R_T-2^T R_T-1)^n in its own frame
    for n in range(1, k + 1):
        velocity = c.root_pos_w[-1] - c.root_pos_w[-2]
        np.testing.assert_allclose(a.root_pos_w[t - 1 + n], c.root_pos_w[-1] + n * velocity, atol=1e-12)
        for got, track in ((a.root_rot_w, c.root_rot_w), (out.props[0].rot_w, clip.props[0].rot_w)):
            r1, r0 = _matrices(track[-1]), _matrices(track[-2])
            want = np.linalg.matrix_power(r1 @ r0.T, n) @ r1
            np.testing.assert_allclose(_matrices(got[t - 1 + n]), want, atol=1e-9)
        r1, r0 = _matrices(c.joint_rot_b[-1]), _matrices(c.joint_rot_b[-2])  # [B, 3, 3]
        step = np.transpose(r0, (0, 2, 1)) @ r1
        want = np.stack([r1[b] @ np.linalg.matrix_power(step[b], n) for b in range(B)])
        np.testing.assert_allclose(_matrices(a.joint_rot_b[t - 1 + n]), want, atol=1e-9)
    assert extend_past_end(clip, 0) is clip


def test_reference_with_a_tail_starts_and_plays_in_the_clip():
    clip = make_demo_clip(DemoConfig(seconds=1.5))  # 30 fps, the control rate
    plain = build_reference(clip, 30.0, "cpu")
    tailed = build_reference(clip, 30.0, "cpu", tail_s=0.2)
    assert plain.played_frames == plain.frames == clip.frames
    assert tailed.played_frames == clip.frames and tailed.frames == clip.frames + 6
    assert int(tailed.start_frames.max()) < clip.frames
    # the clip's own frames are the same reference (positions; the last frame's velocity now has a frame after it)
    t = clip.frames
    np.testing.assert_allclose(tailed.host.body_pos_w[:t], plain.host.body_pos_w, atol=1e-12)
    np.testing.assert_allclose(tailed.host.q[:t], plain.host.q, atol=1e-12)
    np.testing.assert_allclose(tailed.host.body_lin_vel_w[:t - 1], plain.host.body_lin_vel_w[:t - 1], atol=1e-9)
    # a 60-fps clip: the played control frames are the resampled clip's, the tail at least 0.2 s of control frames
    fast = resample(clip, 60.0)
    ref = build_reference(fast, 30.0, "cpu", tail_s=0.2)
    assert ref.played_frames == clip.frames and ref.frames >= clip.frames + 6


@pytest.mark.slow
def test_training_with_a_tail_plays_back_the_clips_frames(tmp_path):
    clip = make_demo_clip(DemoConfig(seconds=1.5))
    cfg = tiny_config(1, hidden_dims=(32, 32), eval_every_s=None)
    cfg.env.termination.tail_s = 0.2
    result = clean(clip, cfg, tmp_path / "run", quiet=True)
    assert result.refined.frames == clip.frames
    with np.load(tmp_path / "run" / "rollout.npz") as roll:
        assert roll["body_pos_w"].shape[0] == clip.frames and roll["max_relaxed_d"].shape[0] == clip.frames
