"""Foot chatter: the step kernel against a float64 NumPy reference, `foot_chatter` against a loop written from its
definition on random feet, and the cases the definition names on synthetic feet and clips."""

import numpy as np
import pytest
import warp as wp

from test_ground_feet import still_motion
from warpclean.analysis.artifacts import AnalysisConfig, analyze, chatter_lag, foot_chatter
from warpclean.clip import Clip
from warpclean.kernels import feet as feet_k
from warpclean.kernels import pose_layout as pose_k

CFG = AnalysisConfig()


def chatter_ref(low, step, fps, cfg=CFG):
    """The definition, frame by frame: inside a stance of >= 0.2 s and >= 0.1 s from its ends, a step > 2 cm;
    or a lift of <= 0.1 s between two such stances."""
    t = len(low)
    contact = [bool(z < cfg.stance_height_m) for z in low]
    runs, s = [], None
    for f in range(t + 1):
        c = f < t and contact[f]
        if c and s is None:
            s = f
        elif not c and s is not None:
            if (f - s) / fps >= cfg.chatter_stance_min_s - 1e-9:
                runs.append((s, f))
            s = None
    out = [False] * t
    for a, b in runs:
        for f in range(a, b):
            edge = round(cfg.chatter_edge_s * fps)
            if a + edge <= f < b - edge and step[f] > cfg.chatter_step_m:
                out[f] = True
    for (_, e0), (s1, _) in zip(runs, runs[1:]):
        if (s1 - e0) / fps <= cfg.chatter_gap_max_s + 1e-9:
            for f in range(e0, s1):
                out[f] = True
    return np.array(out)


@pytest.mark.parametrize("fps", [30.0, 60.0, 120.0])
def test_foot_chatter_matches_the_definition_on_random_feet(fps):
    rng = np.random.default_rng(int(fps))
    for _ in range(20):
        t = 200
        low = np.where(rng.random(t) < 0.8, 0.0, 0.05)  # mostly down, with short and long lifts
        low = np.where(np.repeat(rng.random(t // 10) < 0.3, 10)[:t], 0.1, low)
        step = rng.exponential(0.01, t)
        np.testing.assert_array_equal(foot_chatter(low, step, fps), chatter_ref(low, step, fps))


def test_the_definitions_cases_on_synthetic_feet():
    fps, t = 30.0, 90
    planted = np.zeros(t)
    still = np.zeros(t)
    assert not foot_chatter(planted, still, fps).any()  # a planted foot does not chatter
    jump = still.copy()
    jump[40] = 0.05  # planted, then 5 cm in one frame
    assert np.flatnonzero(foot_chatter(planted, jump, fps)).tolist() == [40]
    near_end = still.copy()
    near_end[1] = near_end[88] = 0.05  # inside the first and last 0.1 s: heel strike, toe-off
    assert not foot_chatter(planted, near_end, fps).any()
    # a swing: the foot lifts smoothly for 0.4 s between two stances, fast while up
    swing_low = np.zeros(t)
    swing_low[30:42] = 0.1 * np.sin(np.linspace(0.0, np.pi, 14)[1:-1])
    swing_step = np.where(swing_low > 0, 0.08, 0.0)
    assert not foot_chatter(swing_low, swing_step, fps).any()
    # a hop: the foot leaves contact for 2 frames (0.07 s) mid-stance and lands 4 cm on
    hop_low = np.zeros(t)
    hop_low[45:47] = 0.03
    hop_step = still.copy()
    hop_step[45:48] = 0.015
    assert np.flatnonzero(foot_chatter(hop_low, hop_step, fps)).tolist() == [45, 46]


def test_chatter_lag_is_one_thirtieth_of_a_second():
    assert [chatter_lag(f) for f in (16.0, 30.0, 60.0, 120.0)] == [1, 1, 2, 4]


def test_step_kernel_matches_numpy(device):
    rng = np.random.default_rng(5)
    char_bodies, t = [3, 5], 17
    total = sum(char_bodies) * t
    pos = rng.normal(size=(total, 3))
    layout = pose_k.pose_layout(char_bodies, t, device)
    foot_char, foot_body = np.array([0, 1, 1], np.int32), np.array([2, 0, 4], np.int32)
    for lag in (1, 3):
        out = wp.empty((t, 3), dtype=float, device=device)
        wp.launch(feet_k.foot_step_displacement, dim=(t, 3),
                  inputs=[wp.array(pos.astype(np.float32), dtype=wp.vec3, device=device), layout,
                          wp.array(foot_char, dtype=wp.int32, device=device),
                          wp.array(foot_body, dtype=wp.int32, device=device), lag], outputs=[out], device=device)
        ref = np.zeros((t, 3))
        base = [0, char_bodies[0] * t]
        for f, (c, b) in enumerate(zip(foot_char, foot_body)):
            p = pos[base[c] + np.arange(t) * char_bodies[c] + b]
            ref[lag:, f] = np.linalg.norm(p[lag:] - p[:-lag], axis=1)
        np.testing.assert_allclose(out.numpy(), ref, atol=1e-5)


def test_analyze_counts_a_shuffling_foot_and_not_a_standing_one(device):
    fps, t = 30.0, 60
    still = analyze(Clip(fps, [still_motion("a", t)]), device)
    assert still.summary.foot_chatter_frames == 0 and not still.foot_chatter.any()
    # the whole body hops 6 cm forward in one frame, twice, both feet planted: a shuffle after a drifting root
    m = still_motion("a", t)
    m.root_pos_w[20:, 0] += 0.06
    m.root_pos_w[40:, 0] += 0.06
    rep = analyze(Clip(fps, [m]), device)
    assert np.flatnonzero(rep.foot_chatter.any(axis=1)).tolist() == [20, 40]
    assert rep.summary.foot_chatter_frames == 2
    js = rep.to_json()
    assert js["summary"]["foot_chatter_frames"] == 2
    assert js["per_frame"]["foot_chatter"]["a"]["left_foot"][20] is True
