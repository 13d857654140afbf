"""Arm depenetration: the clearing turn read off a depth table, the axis path against an exhaustive search, and
arms swung into the body by `warpclean corrupt` turned back out of it, towards the pose they came from."""

import itertools
import json

import numpy as np
import pytest

from conftest import tiny_config
from warpclean.analysis.artifacts import analyze
from warpclean.analysis.mpjpe import per_body_mpjpe
from warpclean.demos.step_reach import CleanDemoConfig, make_demo_clip
from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
from warpclean.edit.depenetrate import DIRECTIONS, arm_roots, choose_axes, clearing_turns, depenetrate_arms


@pytest.fixture(scope="module")
def demo():
    return make_demo_clip(CleanDemoConfig())


def test_the_clearing_turn_is_interpolated_where_the_depth_crosses_the_clearance():
    angles = np.array([0.0, 0.1, 0.2])
    depth = np.array([[[0.03, 0.01, -0.01], [0.03, 0.02, 0.01], [-0.01, 0.02, 0.03]]])  # [T=1, D=3, K=3]
    turn, clears = clearing_turns(depth, angles, 0.0)
    np.testing.assert_allclose(turn, [[0.15, 0.0, 0.0]], atol=1e-12)  # axis 1 never clears: no turn
    np.testing.assert_array_equal(clears, [[True, False, True]])
    turn, _ = clearing_turns(depth, angles, 0.02)
    np.testing.assert_allclose(turn, [[0.05, 0.1, 0.0]], atol=1e-12)


def test_the_axis_path_is_the_cheapest_of_every_path():
    rng = np.random.default_rng(3)
    t, d = 5, 3
    directions = rng.normal(size=(d, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    turn = rng.uniform(0.0, 0.5, (t, d))
    clears = rng.uniform(size=(t, d)) > 0.2
    switch = 0.7

    def cost(path):
        vec = turn[np.arange(t), path][:, None] * directions[list(path)]
        own = sum(turn[i, p] + (0.0 if clears[i, p] else 10.0) for i, p in enumerate(path))
        return own + switch * np.linalg.norm(np.diff(vec, axis=0), axis=1).sum()

    best = min(itertools.product(range(d), repeat=t), key=cost)
    path = choose_axes(turn, clears, directions, switch)
    assert cost(tuple(path)) == pytest.approx(cost(best), abs=1e-12)


def test_the_humanoids_arms_turn_at_the_shoulders(demo):
    ch = demo.characters[0].character
    assert [ch.body_names[b] for b in arm_roots(ch)] == ["right_upper_arm", "left_upper_arm"]
    assert DIRECTIONS.shape == (26, 3)


def test_arms_swung_into_the_body_are_turned_back_out(demo):
    bad = corrupt_clip(demo, CorruptConfig(arm_penetration_m=0.05, device="cpu"))
    keep = bad.copy()
    out, record = depenetrate_arms(bad)
    assert np.array_equal(bad.characters[0].joint_rot_b, keep.characters[0].joint_rot_b)  # the input as it was
    before, after = analyze(bad, "cpu").summary, analyze(out, "cpu").summary
    assert before.self_penetration_max_m > 0.03
    assert after.self_penetration_max_m < 0.01
    arms = record["characters"][0]["arms"]
    assert set(arms) == {"right_upper_arm", "left_upper_arm"}
    assert max(a["depth_max_m"]["after"] for a in arms.values()) == pytest.approx(after.self_penetration_max_m,
                                                                                   abs=2e-3)
    json.dumps(record)
    # only the shoulders turn, and the hands come back towards where they were before the swing
    ch = demo.characters[0].character
    moved = np.flatnonzero(np.any(np.abs(np.abs(np.sum(bad.characters[0].joint_rot_b * out.characters[0].joint_rot_b,
                                                       -1)) - 1) > 1e-9, axis=0))
    assert set(moved) <= {ch.body_index("right_upper_arm"), ch.body_index("left_upper_arm")} and moved.size
    name = demo.characters[0].name
    err_bad, err_out = per_body_mpjpe(bad, demo, "cpu")[name], per_body_mpjpe(out, demo, "cpu")[name]
    for hand in ch.hand_bodies:
        assert err_out[hand] < 0.8 * err_bad[hand]


def test_a_clip_without_penetration_is_left_as_it_is(demo):
    out, record = depenetrate_arms(demo)
    for k in ("root_pos_w", "root_rot_w", "joint_rot_b"):
        np.testing.assert_array_equal(getattr(out.characters[0], k), getattr(demo.characters[0], k))
    assert all(a["frames_turned"] == 0 for a in record["characters"][0]["arms"].values())


def test_the_config_files_turn_it_on():
    from pathlib import Path

    from warpclean.train.config import CleanConfig, load_config

    configs = Path(__file__).resolve().parents[2] / "benchmarks" / "configs"
    assert load_config(configs / "ppo_depenetrate.toml").depenetrate_arms and not CleanConfig().depenetrate_arms
    both = load_config(configs / "ppo_passes_depenetrate.toml")
    assert both.depenetrate_arms and both.hold_stance_feet and both.smooth_reference_s == 0.1


@pytest.mark.slow
def test_clean_trains_on_the_turned_reference_and_records_it(tmp_path, demo):
    from warpclean.train.clean import clean

    bad = corrupt_clip(demo, CorruptConfig(arm_penetration_m=0.05, device="cpu"))
    short = bad.cut(0, 30)
    clean(short, tiny_config(1, depenetrate_arms=True, eval_every_s=None), tmp_path / "run", quiet=True)
    record = json.loads((tmp_path / "run" / "result.json").read_text())["depenetration"]
    assert record["characters"][0]["arms"]["right_upper_arm"]["depth_max_m"]["after"] < 0.01


def test_a_hand_pushed_into_another_character_is_turned_out_of_it():
    from warpclean.demos.duo import make_duo_clip

    duo = make_duo_clip()
    out, record = depenetrate_arms(duo)
    arms = {c["name"]: c["arms"] for c in record["characters"]}
    pushing = arms["WalkerA"]["right_upper_arm"]["depth_max_m"]
    assert pushing["before"] > 0.03 and pushing["after"] < 0.01  # A's hand out of B's chest
    a, b = duo.characters[0], out.characters[0]
    moved = np.flatnonzero(np.any(np.abs(np.abs(np.sum(a.joint_rot_b * b.joint_rot_b, -1)) - 1) > 1e-9, axis=0))
    assert set(moved) <= set(arm_roots(a.character)) and moved.size
    np.testing.assert_array_equal(out.characters[0].root_pos_w, a.root_pos_w)  # the walkers' paths as they were


def test_first_reach_against_a_loop_over_frames():
    from warpclean.edit.arm_sweep import first_reach

    def by_frame(depth, angles, target):
        out = np.full(depth.shape[0], np.nan)
        for i, row in enumerate(depth):
            hits = np.flatnonzero(row >= target)
            if hits.size:
                j = int(hits[0])
                out[i] = 0.0 if j == 0 else angles[j - 1] + (target - row[j - 1]) / (row[j] - row[j - 1]) * (
                    angles[j] - angles[j - 1])
        return out

    rng = np.random.default_rng(5)
    angles = np.linspace(0.0, 1.2, 41)
    depth = np.cumsum(rng.normal(0.0, 0.01, (400, 41)), axis=1)
    got, want = first_reach(depth, angles, 0.02), by_frame(depth, angles, 0.02)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got[~np.isnan(got)], want[~np.isnan(want)], rtol=0, atol=1e-12)
    assert np.isnan(got).any() and (got == 0.0).any() and ((got > 0) & (got < 1.2)).any()  # all three cases


def test_the_progress_bar_counts_every_arm_s_passes(demo, capsys):
    bad = corrupt_clip(demo, CorruptConfig(arm_penetration_m=0.05, device="cpu"))
    depenetrate_arms(bad, progress=True)
    lines = [ln for ln in capsys.readouterr().err.replace("\r", "\n").splitlines() if "ETA" in ln]
    assert lines and "it 12/12" in lines[-1] and "100.0%" in lines[-1]  # 2 arms x 6 passes, however many ran
