"""Foot lock: the stance offsets against a hand-made slip, and feet that the slide artifact set skating held still
again by the leg IK, the rest of the body as it was."""

import numpy as np
import pytest

from conftest import tiny_config
from warpclean.analysis.artifacts import analyze
from warpclean.demos.step_reach import CleanDemoConfig, make_demo_clip
from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
from warpclean.edit.foot_lock import lock_feet, stance_offsets


def test_a_stance_s_slip_is_taken_back_about_its_middle_and_blended_across_the_swing():
    fps, t = 10.0, 30
    slip = np.zeros((t, 2))
    slip[0:10] = [0.2, 0.0]  # the first stance slides forwards at 0.2 m/s
    slip[20:30] = [0.0, -0.1]
    off = stance_offsets([(0, 10), (20, 30)], slip, fps)
    slid = 0.2 * np.arange(10) / fps
    np.testing.assert_allclose(off[0:10, 0], slid.mean() - slid, atol=1e-12)  # the contact point stays put
    np.testing.assert_allclose(off[0:10, 0] + slid, slid.mean(), atol=1e-12)
    np.testing.assert_allclose(off[0:10].mean(axis=0), 0.0, atol=1e-12)  # centred: the foot is at its mid-stance
    np.testing.assert_allclose(off[20:30, 1], -(-0.1 * np.arange(10) / fps - (-0.1 * np.arange(10) / fps).mean()))
    # across the swing from one stance's last offset to the next's first, monotonically
    swing = off[9:21, 0]
    assert np.all(np.diff(swing) >= -1e-12) and swing[0] == off[9, 0] and swing[-1] == off[20, 0]
    np.testing.assert_array_equal(stance_offsets([], slip, fps), 0.0)


@pytest.fixture(scope="module")
def demo():
    return make_demo_clip(CleanDemoConfig())


def test_feet_set_skating_are_held_still_again(demo):
    skating = corrupt_clip(demo, CorruptConfig(slide_m_s=0.3, device="cpu"))
    keep = skating.copy()
    locked, record = lock_feet(skating)
    np.testing.assert_array_equal(skating.characters[0].joint_rot_b, keep.characters[0].joint_rot_b)
    clean, given, out = (analyze(c, "cpu").summary for c in (demo, skating, locked))
    assert given.foot_skate_m_s > clean.foot_skate_m_s + 0.15
    assert out.foot_skate_m_s < clean.foot_skate_m_s + 0.05  # back near the keyframed feet
    m0, m1 = skating.characters[0], locked.characters[0]
    np.testing.assert_array_equal(m1.root_pos_w, m0.root_pos_w)
    ch = m0.character
    legs = [ch.body_index(n) for n in ("right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin",
                                       "left_foot")]
    others = [b for b in range(ch.body_count) if b not in legs]
    np.testing.assert_array_equal(m1.joint_rot_b[:, others], m0.joint_rot_b[:, others])
    feet = record["characters"][0]["feet"]
    assert all(f["stances"] > 0 and f["max_ik_residual_m"] < 0.02 for f in feet.values())  # within reach
    assert max(f["slip_m_s"] for f in feet.values()) > 0.15


def test_the_config_file_turns_it_on():
    from pathlib import Path

    from warpclean.train.config import CleanConfig, load_config

    cfg = load_config(Path(__file__).resolve().parents[2] / "benchmarks" / "configs" / "ppo_passes_lock.toml")
    assert cfg.lock_feet and cfg.hold_stance_feet and cfg.depenetrate_arms and not CleanConfig().lock_feet


@pytest.mark.slow
def test_clean_records_the_lock(tmp_path, demo):
    import json

    from warpclean.train.clean import clean

    skating = corrupt_clip(demo, CorruptConfig(slide_m_s=0.3, device="cpu")).cut(0, 40)
    clean(skating, tiny_config(1, lock_feet=True, eval_every_s=None), tmp_path / "run", quiet=True)
    feet = json.loads((tmp_path / "run" / "result.json").read_text())["foot_lock"]["characters"][0]["feet"]
    assert set(feet) == {"right_foot", "left_foot"}
