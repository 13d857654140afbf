"""benchmarks/bench_reclean.py keys the left knee where it swings: the nearest frame to 60% of the clip whose knee
key moves no planted foot (a key on the stance leg the physics can only meet by moving the whole body)."""

import sys
from pathlib import Path

from conftest import DEEPMIMIC, needs_shared
from warpclean.analysis.artifacts import analyze
from warpclean.io.deepmimic import load_deepmimic
from warpclean.keys import blend_keys, displaced_stance_feet, keys_from_values
from warpclean.loop import loop_clip
from warpclean.train.reclean import RecleanCfg

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_reclean import default_keys  # noqa: E402


def _knee_moves_a_planted_foot(clip, stance, frame: int) -> bool:
    knee = keys_from_values(clip, [(None, frame, "left_knee", (60.0,))])
    return bool(displaced_stance_feet(blend_keys(clip, knee, RecleanCfg().window_s), clip, knee, stance))


@needs_shared(DEEPMIMIC)
def test_knee_key_moves_off_the_stance_to_the_nearest_swing_frame():
    clip = loop_clip(load_deepmimic(DEEPMIMIC / "humanoid3d_walk.txt"), 10.0)  # the 10-s walk of the GPU bench
    stance = analyze(clip, device="cpu").stance_by_foot()
    layer = default_keys(clip)
    (joints,) = layer.keys.values()
    assert [int(f) for f in joints["right_elbow"].frames] == [int(0.4 * clip.frames)]  # the arm keys stay put
    (knee_frame,) = [int(f) for f in joints["left_knee"].frames]
    nominal = int(0.6 * clip.frames)
    assert _knee_moves_a_planted_foot(clip, stance, nominal)  # this walk's 60% falls on the left stance
    assert knee_frame != nominal and not _knee_moves_a_planted_foot(clip, stance, knee_frame)
    reach = abs(knee_frame - nominal)  # nothing nearer to 60% would have done
    assert all(_knee_moves_a_planted_foot(clip, stance, f) for f in range(nominal - reach + 1, nominal + reach))
