"""Ground alignment: the clip's ground level read from its lowest point per frame and taken off the root height."""

import numpy as np
import pytest

from conftest import DEEPMIMIC, needs_shared, tiny_config
from test_ground_feet import FOOT_DROP, still_motion
from warpclean.clip import Clip
from warpclean.edit.ground_align import GroundAlignCfg, align_ground, ground_level


def windowed_percentile(x, half, q):
    """float64 reference: the q-th percentile of x over frames i-half .. i+half (cut at the ends)."""
    return np.array([np.percentile(x[max(i - half, 0):i + half + 1], q) for i in range(x.size)])


def test_ground_level_is_the_windowed_low_percentile_of_the_lowest_point():
    rng = np.random.default_rng(7)
    fps, t = 30.0, 200
    lowest = 0.03 + 0.005 * rng.standard_normal(t)
    cfg = GroundAlignCfg(window_s=1.0, percentile=20.0, smooth_s=0.0)
    np.testing.assert_allclose(ground_level(lowest, fps, cfg), windowed_percentile(lowest, 15, 20.0), atol=1e-12)


def test_a_sunk_walk_and_a_jump_s_flight_give_their_ground_not_the_flight():
    fps, t = 30.0, 150
    sunk = np.full(t, -0.035)
    sunk[60:75] = 0.4  # a half-second flight: the landings on either side hold the window's low percentile
    level = ground_level(sunk, fps)
    np.testing.assert_allclose(level, -0.035, atol=2e-3)
    drifting = np.linspace(0.0, 0.06, t)  # a ground plane that wanders 6 cm over 5 s is followed
    assert np.abs(ground_level(drifting, fps) - drifting)[30:-30].max() < 0.01
    with pytest.raises(ValueError, match="non-empty"):
        ground_level(np.zeros(0), fps)


def test_align_ground_moves_only_the_root_height_and_leaves_the_input():
    fps, t = 30.0, 60
    clip = Clip(fps, [still_motion("a", t, root_z=FOOT_DROP + 0.04)])
    lowest = np.full((t, 1), 0.04)  # floating 4 cm over the whole clip
    before = clip.characters[0].root_pos_w.copy()
    aligned, summary = align_ground(clip, lowest)
    np.testing.assert_array_equal(clip.characters[0].root_pos_w, before)  # the input is not changed
    moved = aligned.characters[0].root_pos_w - before
    np.testing.assert_allclose(moved[:, :2], 0.0)
    np.testing.assert_allclose(moved[:, 2], -0.04, atol=1e-9)
    np.testing.assert_array_equal(aligned.characters[0].joint_rot_b, clip.characters[0].joint_rot_b)
    assert summary["offset_mean_m"] == [pytest.approx(0.04)]
    with pytest.raises(ValueError, match=r"\[60, 1\]"):
        align_ground(clip, lowest[:10])


@needs_shared(DEEPMIMIC / "humanoid3d_jump.txt")
def test_the_sunk_jump_comes_back_to_its_own_ground():
    from warpclean.analysis.artifacts import analyze
    from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
    from warpclean.io.deepmimic import load_deepmimic

    jump = load_deepmimic(DEEPMIMIC / "humanoid3d_jump.txt")
    sunk = corrupt_clip(jump, CorruptConfig(sink_m=0.035, device="cpu"))
    own = np.median(ground_level(analyze(jump, device="cpu").lowest_point_m[:, 0], float(jump.fps)))
    aligned, summary = align_ground(sunk, analyze(sunk, device="cpu").lowest_point_m)
    assert summary["offset_mean_m"][0] == pytest.approx(own - 0.035, abs=0.005)
    rise = aligned.characters[0].root_pos_w[:, 2] - sunk.characters[0].root_pos_w[:, 2]
    assert np.median(rise) == pytest.approx(0.035 - own, abs=0.005)


def test_the_config_file_turns_it_on():
    from pathlib import Path

    from warpclean.train.config import CleanConfig, load_config

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "configs" / "ppo_ground_align.toml"
    assert load_config(path).align_ground and not CleanConfig().align_ground


@pytest.mark.slow
def test_clean_trains_on_the_aligned_reference_and_says_how_far_it_moved(tmp_path):
    import json

    from warpclean.train.clean import clean

    fps, t = 30.0, 45
    floating = Clip(fps, [still_motion("a", t, root_z=FOOT_DROP + 0.04)])
    cfg = tiny_config(1, align_ground=True, eval_every_s=None)
    clean(floating, cfg, tmp_path / "run", quiet=True)
    summary = json.loads((tmp_path / "run" / "result.json").read_text())["ground_align"]
    assert summary["offset_mean_m"][0] == pytest.approx(0.04, abs=0.005)
