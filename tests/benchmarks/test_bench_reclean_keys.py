"""benchmarks/bench_reclean.py keys the left knee in the middle of the left leg's swing nearest 60% of the clip,
where an animator keys a swing knee (not on the stance leg, nor at the last stance frame before the foot lifts)."""

import sys
from pathlib import Path

import numpy as np

from conftest import DEEPMIMIC, needs_shared
from warpclean.analysis.artifacts import analyze
from warpclean.io.deepmimic import load_deepmimic
from warpclean.keys import blend_keys, displaced_stance_feet, keys_from_values
from warpclean.edit.loop import loop_clip
from warpclean.keys.reclean import RecleanCfg

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from bench_reclean import default_keys, mid_swing_frame, null_keys, reward_overrides  # noqa: E402


def _swing(pattern: str) -> np.ndarray:
    return np.array([c == "." for c in pattern])  # "S" stance, "." swing


def test_mid_swing_frame_takes_the_middle_of_the_whole_swing_nearest():
    #                 0123456789012345678901234
    swing = _swing("..SSSS....SSSS......SSS..")
    # swings 0-1 and 23-24 are cut by the clip's ends; whole ones: 6-9 (middle 8) and 14-19 (middle 17)
    assert mid_swing_frame(swing, near=12, after=0) == 8  # 8 and 17 are 4 and 5 away
    assert mid_swing_frame(swing, near=14, after=0) == 17
    assert mid_swing_frame(swing, near=12, after=8) == 17  # only middles after `after`
    assert mid_swing_frame(swing, near=12, after=17) is None
    assert mid_swing_frame(_swing("SSSSSS"), near=3, after=0) is None  # never lifts
    assert mid_swing_frame(_swing("SS...."), near=3, after=0) is None  # the one swing runs off the end


@needs_shared(DEEPMIMIC)
def test_knee_key_lands_in_the_middle_of_a_left_swing_of_the_walk():
    clip = loop_clip(load_deepmimic(DEEPMIMIC / "humanoid3d_walk.txt"), 10.0)  # the 10-s walk of the GPU bench
    stance = analyze(clip, device="cpu").stance_by_foot()
    left = stance[(clip.characters[0].name, "left_foot")]
    layer = default_keys(clip)
    (joints,) = layer.keys.values()
    assert [int(f) for f in joints["right_elbow"].frames] == [int(0.4 * clip.frames)]  # the arm keys stay put
    (knee,) = [int(f) for f in joints["left_knee"].frames]
    assert not left[knee]
    first, last = knee, knee  # the swing around the key, and the key in its middle
    while not left[first - 1]:
        first -= 1
    while not left[last + 1]:
        last += 1
    assert knee == first + (last - first + 1) // 2
    assert abs(knee - int(0.6 * clip.frames)) < clip.fps  # the swing nearest 60%: within a second of it
    knee_key = keys_from_values(clip, [(None, knee, "left_knee", (60.0,))])
    assert not displaced_stance_feet(blend_keys(clip, knee_key, RecleanCfg().window_s), clip, knee_key, stance)


def test_null_keys_hold_the_clips_own_rotations():
    """`null_keys`: the same frames and joints as the bench's keys, each rotation the clip's own at its frame. The
    blend then leaves the keyed frames and every frame outside the windows as they were; inside a window it holds
    the joint near its keyed pose, far less than the bench's keys move it."""
    from warpclean import quat
    from warpclean.demos.step_reach import make_demo_clip
    from warpclean.keys import inside_windows, key_errors_deg

    clip = make_demo_clip()
    layer = default_keys(clip)
    null = null_keys(layer, clip)
    for name, joints in layer.keys.items():
        assert null.keys[name].keys() == joints.keys()
        for joint, k in joints.items():
            np.testing.assert_array_equal(null.keys[name][joint].frames, k.frames)
    assert max(key_errors_deg(clip, layer).values()) > 20.0  # the bench's keys do change the clip
    assert max(key_errors_deg(clip, null).values()) < 1e-4
    window = RecleanCfg().window_s

    def moved_deg(keys):
        a, b = clip.characters[0].joint_rot_b, blend_keys(clip, keys, window).characters[0].joint_rot_b
        return np.degrees(quat.angle(quat.mul(quat.conj(a), b))).max(axis=1)

    moved, outside = moved_deg(null), ~inside_windows(null, clip, window)
    assert moved[outside].max() < 1e-6 and moved[null.keyed_frames()].max() < 1e-3
    assert moved.max() < 0.5 * moved_deg(layer).max()


def test_reward_overrides_name_reward_fields_only():
    """--reward NAME=VALUE sets RewardCfg fields of the re-cleans; a name RewardCfg lacks, or no value, is refused."""
    import pytest

    assert reward_overrides(None) == [] and reward_overrides(["w_foot_slip=0.45", "k_pos=100"]) == [
        ("w_foot_slip", 0.45), ("k_pos", 100.0)]
    for bad in ("w_no_such=1", "w_foot_slip", "w_foot_slip="):
        with pytest.raises(SystemExit, match="--reward"):
            reward_overrides([bad])
