"""Pops (capture glitches): detection against a brute-force NumPy reference, the analysis, and their repair."""

import numpy as np
import pytest

from warpclean import quat
from warpclean.analysis.artifacts import analyze
from warpclean.analysis.pops import pop_deviation, pop_half_window, pop_threshold, repair_pops, runs_of
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.train.reference_passes import repaired_reference_clip


def brute_force_deviation(pos: np.ndarray, h: int) -> np.ndarray:
    out = np.zeros(pos.shape[0])
    for t in range(pos.shape[0]):
        window = pos[max(t - h, 0):t + h + 1]  # [W, B, 3], cut at the ends
        for b in range(pos.shape[1]):
            med = np.array([np.median(window[:, b, k]) for k in range(3)])
            out[t] = max(out[t], float(np.linalg.norm(pos[t, b] - med)))
    return out


@pytest.mark.parametrize("h,frames", [(2, 40), (3, 40), (6, 40), (3, 7), (3, 6), (2, 3)])
def test_pop_deviation_matches_brute_force(h, frames):
    # 7 frames at h=3: one full window; 6 and 3 frames: every window cut by the clip's ends
    rng = np.random.default_rng(h + frames)
    pos = rng.normal(size=(frames, 5, 3))
    np.testing.assert_allclose(pop_deviation(pos, h), brute_force_deviation(pos, h), atol=1e-12)


def test_window_and_threshold_by_hand():
    assert pop_half_window(30.0, 0.05) == 2 and pop_half_window(120.0, 0.05) == 6
    assert pop_threshold(60.0, 3, 0.25, 150.0) == 0.25
    assert pop_threshold(30.0, 2, 0.25, 150.0) == pytest.approx(0.5 * 150.0 * (2 / 30) ** 2)
    assert runs_of(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)) == [[1, 3], [4, 5], [7, 8]]
    assert runs_of(np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], bool)) == [[1, 3], [5, 6], [7, 10]]
    assert runs_of(np.zeros(4, bool)) == []


@pytest.fixture(scope="module")
def demo():
    return make_demo_clip(DemoConfig(seconds=2.0))


def popped(demo):
    """The demo with a lost track: the root 0.6 m aside at frame 20; the legs swapped and the right thigh thrown
    forward over frames 40-41."""
    clip = demo.copy()
    m = clip.characters[0]
    m.root_pos_w[20] += [0.0, 0.6, 0.1]
    ch = m.character
    for a, b in (("left_thigh", "right_thigh"), ("left_shin", "right_shin")):
        i, j = ch.body_index(a), ch.body_index(b)
        m.joint_rot_b[40:42, [i, j]] = m.joint_rot_b[40:42, [j, i]]
    k = ch.body_index("right_thigh")
    m.joint_rot_b[40:42, k] = quat.mul(quat.from_axis_angle([0.0, 1.0, 0.0], -1.2), m.joint_rot_b[40:42, k])
    return clip


def test_smooth_clip_has_no_pops(demo):
    report = analyze(demo, device="cpu")
    assert report.summary.pop_frames == 0 and report.pop_deviation_m.max() < 0.5 * report.pop_threshold_m
    assert "none (no body > 33 cm off its neighbours)" in report.table()


def test_glitches_are_found_at_their_frames(demo):
    report = analyze(popped(demo), device="cpu")
    assert np.flatnonzero(report.pop_flags()[:, 0]).tolist() == [20, 40, 41]
    assert report.summary.pop_frames == 3
    assert "3 frames (20, 40, 41)" in report.table()
    assert len(report.to_json()["per_frame"]["pop_deviation_m"]["Performer"]) == demo.frames


def test_repair_bridges_the_runs_and_keeps_the_rest(demo):
    clip = popped(demo)
    flags = np.zeros((clip.frames, 1), bool)
    flags[[0, 20, 40, 41, clip.frames - 1], 0] = True
    fixed = repair_pops(clip, flags)
    a, b = clip.characters[0], fixed.characters[0]
    keep = ~flags[:, 0]
    np.testing.assert_array_equal(b.root_pos_w[keep], a.root_pos_w[keep])
    np.testing.assert_array_equal(b.joint_rot_b[keep], a.joint_rot_b[keep])
    np.testing.assert_allclose(b.root_pos_w[20], 0.5 * (a.root_pos_w[19] + a.root_pos_w[21]), atol=1e-12)
    w = np.array([1 / 3, 2 / 3])
    n = a.joint_rot_b.shape[1]
    want = quat.slerp(np.broadcast_to(a.joint_rot_b[39], (2, n, 4)), np.broadcast_to(a.joint_rot_b[42], (2, n, 4)),
                      np.repeat(w[:, None], n, 1))
    np.testing.assert_allclose(b.joint_rot_b[40:42], want, atol=1e-12)
    np.testing.assert_array_equal(b.root_pos_w[0], a.root_pos_w[1])  # the ends hold their good neighbour
    np.testing.assert_array_equal(b.root_pos_w[-1], a.root_pos_w[-2])
    assert clip.characters[0].root_pos_w[20, 1] != b.root_pos_w[20, 1]  # the input is not modified


def test_cleanup_reference_is_the_repaired_clip(demo, capsys):
    clip = popped(demo)
    report = analyze(clip, device="cpu")
    target = repaired_reference_clip(clip, report, quiet=False)
    assert "3 popping frames (20, 40, 41) bridged" in capsys.readouterr().err
    assert analyze(target, device="cpu").summary.pop_frames == 0
    assert repaired_reference_clip(demo, analyze(demo, device="cpu"), quiet=False) is demo

