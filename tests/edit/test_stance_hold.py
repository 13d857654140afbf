"""Stance hold: the contact velocity of a foot's corners, the drift read from planted feet, and a drifting clip
brought back onto its planted feet (a synthetic stand and the shared walk)."""

import numpy as np
import pytest

from conftest import DEEPMIMIC, needs_shared, tiny_config
from test_ground_feet import FOOT_DROP, still_motion
from warpclean import quat
from warpclean.clip import Clip
from warpclean.edit.stance_hold import StanceHoldCfg, contact_velocity, drift_velocity, hold_stance_feet


def test_contact_velocity_follows_the_point_the_foot_turns_about():
    fps, t = 30.0, 20
    box = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.05, 0.05) for z in (0.0, 0.05)])  # 8 corners
    # sliding flat at 0.3 m/s: every touching corner moves so
    slide = box[None] + np.arange(t)[:, None, None] / fps * np.array([0.3, 0.0, 0.0])
    h, v = contact_velocity(slide, fps)
    np.testing.assert_allclose(h, 0.0, atol=1e-12)
    np.testing.assert_allclose(v, np.tile([0.3, 0.0], (t, 1)), atol=1e-9)
    # rolling over the toe (the front bottom edge, x = 0.1): the heel rises, the toe stays put
    angle = np.linspace(0.0, 0.6, t)
    rot = quat.from_axis_angle(np.tile([0.0, 1.0, 0.0], (t, 1)), angle)  # about y through the toe edge
    toe = np.array([0.1, 0.0, 0.0])
    roll = toe + quat.rotate(rot[:, None], np.broadcast_to(box - toe, (t, 8, 3)))
    h, v = contact_velocity(roll, fps)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)


def test_drift_velocity_is_read_on_planted_feet_and_carried_across_swings():
    fps, t = 30.0, 90
    heights = np.zeros((t, 2))
    heights[30:45, 0] = 0.1  # foot 0 swings for 0.5 s
    vel = np.tile([0.2, -0.1], (t, 2, 1)).astype(float)
    vel[30:45, 0] = [3.0, 0.0]  # a swinging foot moves fast: not drift
    drift = drift_velocity(heights, vel, fps, StanceHoldCfg(smooth_s=0.0))
    np.testing.assert_allclose(drift, np.tile([0.2, -0.1], (t, 1)), atol=1e-9)
    # feet never down for 0.15 s: nothing to read the drift from
    hop = np.tile(np.where(np.arange(t) % 4 < 2, 0.0, 0.1)[:, None], (1, 2))
    assert drift_velocity(hop, vel, fps) is None


def standing(t, fps, velocity):
    """A still stand floating 3 cm (contact is read against the clip's own ground), the root moving at velocity."""
    return still_motion("a", t, FOOT_DROP + 0.03, velocity, fps)


def test_a_drifting_stand_is_put_back_on_its_feet():
    fps, t = 30.0, 120
    drifting = Clip(fps, [standing(t, fps, (0.3, 0.1, 0.0))])
    held, summary = hold_stance_feet(drifting)
    root = held.characters[0].root_pos_w
    np.testing.assert_allclose(root[:, :2], 0.0, atol=2e-3)  # back where the feet stand
    np.testing.assert_array_equal(root[:, 2], drifting.characters[0].root_pos_w[:, 2])  # heights untouched
    np.testing.assert_array_equal(held.characters[0].joint_rot_b, drifting.characters[0].joint_rot_b)
    assert summary["offset_max_m"][0] == pytest.approx(np.hypot(0.3, 0.1) * (t - 1) / fps, rel=1e-2)
    assert drifting.characters[0].root_pos_w[-1, 0] > 1.0  # the input is left as it was
    still, summary = hold_stance_feet(Clip(fps, [standing(t, fps, (0.0, 0.0, 0.0))]))
    np.testing.assert_allclose(still.characters[0].root_pos_w[:, :2], 0.0, atol=1e-9)


@needs_shared(DEEPMIMIC / "humanoid3d_walk.txt")
def test_the_walk_with_a_drifting_root_comes_back_to_the_capture():
    from warpclean.analysis.mpjpe import clip_mpjpe
    from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
    from warpclean.io.deepmimic import load_deepmimic
    from warpclean.edit.loop import loop_clip

    walk = loop_clip(load_deepmimic(DEEPMIMIC / "humanoid3d_walk.txt"), 4.0)
    drifting = corrupt_clip(walk, CorruptConfig(root_drift_m_s=0.3, device="cpu"))
    held, _ = hold_stance_feet(drifting)
    assert clip_mpjpe(drifting, walk, "cpu")["global_m"] > 0.5
    assert clip_mpjpe(held, walk, "cpu")["global_m"] < 0.08  # 76 cm -> 6 cm over the 5-s walk


def test_the_config_file_turns_it_on():
    from pathlib import Path

    from warpclean.train.config import CleanConfig, load_config

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "configs" / "ppo_stance_hold.toml"
    assert load_config(path).hold_stance_feet and not CleanConfig().hold_stance_feet


@pytest.mark.slow
def test_clean_trains_on_the_held_reference_and_says_how_far_it_moved(tmp_path):
    import json

    from warpclean.train.clean import clean

    fps, t = 30.0, 45
    drifting = Clip(fps, [standing(t, fps, (0.3, 0.0, 0.0))])
    cfg = tiny_config(1, hold_stance_feet=True, eval_every_s=None)
    clean(drifting, cfg, tmp_path / "run", quiet=True)
    summary = json.loads((tmp_path / "run" / "result.json").read_text())["stance_hold"]
    assert summary["offset_max_m"][0] == pytest.approx(0.3 * (t - 1) / fps, rel=1e-2)


def test_slide_slack_adds_the_roots_drift_to_the_kernels_slack():
    """TerminationCfg.slide_slack: the reference root's drift against its planted feet, added to the slack the
    relaxed error subtracts (kappa times the slack array), the reference's own rho untouched."""
    from warpclean.env.reference import build_reference

    fps, t = 30.0, 90
    velocity = (0.3, 0.1, 0.0)
    drifting = Clip(fps, [standing(t, fps, velocity)])
    plain = build_reference(drifting, 30.0, "cpu")
    slack = build_reference(drifting, 30.0, "cpu", kappa=3.0, slide_slack=1.0)
    np.testing.assert_array_equal(slack.rho_host, plain.rho_host)
    added = 3.0 * (slack.rho.numpy() - plain.rho.numpy())
    expected = np.hypot(*velocity[:2]) * np.arange(t) / fps  # how far the root has run from the still feet
    np.testing.assert_allclose(added[:t], expected, atol=0.01)
    still = Clip(fps, [standing(t, fps, (0.0, 0.0, 0.0))])
    assert np.abs(build_reference(still, 30.0, "cpu", kappa=3.0, slide_slack=1.0).rho.numpy()
                  - build_reference(still, 30.0, "cpu").rho.numpy()).max() < 1e-6
    with pytest.raises(ValueError, match="kappa"):
        build_reference(drifting, 30.0, "cpu", kappa=0.0, slide_slack=1.0)
