"""Several clips' references laid end to end: the arrays are the clips' own, each episode stays in its clip, and the
observation at a frame of the set is the one the clip alone gives there."""

import copy

import numpy as np
import pytest
import torch

from warpclean.demos.step_reach import make_demo_clip
from warpclean.env.config import TrackingEnvCfg
from warpclean.env.reference import build_reference
from warpclean.env.tracking_env import TrackingEnv
from warpclean.prior.reference_set import concatenate_references

REACH = 3  # the observation's furthest future frame


def two_clips():
    demo = make_demo_clip()
    other = copy.deepcopy(demo)
    c = other.characters[0]
    keep = 70
    c.root_pos_w, c.root_rot_w, c.joint_rot_b = c.root_pos_w[:keep] + [2.0, -1.0, 0.0], c.root_rot_w[:keep], \
        c.joint_rot_b[:keep]
    return demo, other


def built(cfg):
    return [build_reference(c, cfg.sim.control_hz, "cpu", tail_s=0.2) for c in two_clips()]


def test_the_set_holds_each_clip_s_arrays_and_starts():
    cfg = TrackingEnvCfg(num_envs=1)
    refs = built(cfg)
    ref, segments = concatenate_references(refs, ["demo", "short"], REACH)
    f0, f1 = refs[0].frames, refs[1].frames
    assert ref.frames == f0 + f1 and [s["first"] for s in segments] == [0, f0]
    np.testing.assert_array_equal(ref.host.body_pos_w[f0:], refs[1].host.body_pos_w)
    np.testing.assert_array_equal(ref.q.numpy()[:f0], refs[0].q.numpy())
    np.testing.assert_array_equal(ref.rho.numpy()[f0:], refs[1].rho.numpy())
    # each clip's episodes end where its future frames are still its own
    assert [s["last"] for s in segments] == [f0 - 1 - REACH, f0 + f1 - 1 - REACH]
    assert ref.episode_last[:f0].eq(f0 - 1 - REACH).all() and ref.episode_last[f0:].eq(f0 + f1 - 1 - REACH).all()
    want = torch.cat([refs[0].start_frames, refs[1].start_frames + f0])
    want = want[ref.episode_last[want] > want]
    assert torch.equal(ref.start_frames, want) and ref.start_frames.numel() > 0
    assert (ref.start_frames[ref.start_frames >= f0] >= f0).all()


def test_an_episode_sees_its_own_clip_and_times_out_at_its_end():
    cfg = TrackingEnvCfg(num_envs=2)
    refs = built(cfg)
    ref, segments = concatenate_references(refs, ["demo", "short"], REACH)
    both, alone = TrackingEnv(ref, cfg, device="cpu", seed=0), TrackingEnv(refs[1], cfg, device="cpu", seed=0)
    local = 10
    both.reset(torch.ones(2, dtype=torch.bool), random_start=False, frame=segments[1]["first"] + local)
    alone.reset(torch.ones(2, dtype=torch.bool), random_start=False, frame=local)
    np.testing.assert_allclose(both.obs.numpy(), alone.obs.numpy(), atol=1e-4)
    assert both.last_frame.eq(segments[1]["last"]).all() and alone.last_frame.eq(refs[1].frames - 1).all()
    # started three frames before its clip's last: the third step times out, the two before do not
    both.reset(torch.ones(2, dtype=torch.bool), random_start=False, frame=segments[0]["last"] - 3)
    zero = torch.zeros(2, both.num_actions)
    outs = [both.step(zero)[3]["time_outs"] for _ in range(3)]
    assert not outs[0].any() and not outs[1].any()
    assert bool(outs[2].all()) or bool(both.terminated_agent.all())


def test_a_set_refuses_what_a_prior_cannot_track():
    cfg = TrackingEnvCfg(num_envs=1)
    demo = make_demo_clip()
    duo = copy.deepcopy(demo)
    duo.characters.append(copy.deepcopy(duo.characters[0]))
    duo.characters[1].name = "b"
    two = build_reference(duo, cfg.sim.control_hz, "cpu")
    with pytest.raises(ValueError, match="2 characters"):
        concatenate_references([build_reference(demo, cfg.sim.control_hz, "cpu"), two], ["a", "duo"], REACH)
    with pytest.raises(ValueError, match="at least one"):
        concatenate_references([], [], REACH)


def test_the_prior_s_references_go_through_the_per_clip_job_s_passes():
    """prior.train.set_reference: each clip through `train.reference_passes` as `clean()` takes it, so a prior
    learns on the references a per-clip job with the same config tracks."""
    from warpclean.analysis.artifacts import analyze
    from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
    from warpclean.env.reference import reference_for
    from warpclean.prior.train import set_reference
    from warpclean.train.config import CleanConfig
    from warpclean.train.reference_passes import reference_clip

    demo = make_demo_clip()
    jittery = corrupt_clip(demo, CorruptConfig(jitter_rad=0.02, device="cpu"))
    cfg = CleanConfig(device="cpu", smooth_reference_s=0.1, depenetrate_arms=True)
    ref, segments = set_reference([jittery], cfg, "cpu")
    target, records = reference_clip(jittery, analyze(jittery, "cpu"), cfg, "cpu")
    assert records["depenetration"] is not None and target is not jittery
    own = reference_for(target, cfg.env, "cpu")
    n = min(segments[0]["last"] + 1, own.frames)  # the prior's reference runs on into a tail of its own
    np.testing.assert_allclose(ref.q.numpy()[:n], own.q.numpy()[:n], atol=1e-6)
    plain = reference_for(jittery, cfg.env, "cpu")
    assert np.abs(ref.q.numpy()[:n] - plain.q.numpy()[:n]).max() > 1e-3  # the passes did change it
