"""The pre-pass that moves characters apart where they overlap (`warpclean.edit.separate`)."""

import json

import numpy as np
import pytest

from test_penetration import segment_distance_ref
from warpclean.analysis.artifacts import analyze
from warpclean.clip import Clip
from warpclean.demos.duo import CleanDuoConfig, make_duo_clip
from warpclean.edit.separate import SeparationCfg, _InterDepths, gaussian_smooth, separate_characters

DEVICE = "cpu"
FLOAT32_M = 2e-5  # m: what float32 kernels may differ by on coordinates of a few metres


@pytest.fixture(scope="module")
def duo():
    return make_duo_clip()


def test_gaussian_smooth_against_numpy():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(40, 2, 2))
    sigma = 3.0
    half = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma) ** 2)
    k /= k.sum()
    want = np.empty_like(x)
    for i in range(2):
        for j in range(2):
            padded = np.concatenate([np.full(half, x[0, i, j]), x[:, i, j], np.full(half, x[-1, i, j])])
            want[:, i, j] = np.convolve(padded, k, mode="valid")
    np.testing.assert_allclose(gaussian_smooth(x, sigma), want, atol=1e-12)
    np.testing.assert_array_equal(gaussian_smooth(x, 0.0), x)


def test_shifted_inter_depths_against_float64_reference(duo):
    depths = _InterDepths(duo, DEVICE)
    rng = np.random.default_rng(1)
    offsets = rng.uniform(-0.3, 0.3, (2, duo.frames, 2, 2))
    got = depths.pair_depths(offsets)
    radius = depths.radius.numpy().astype(np.float64)
    for k in range(2):
        shift = np.zeros(depths.seg0.shape)
        shift[..., :2] = offsets[k][:, depths.shape_char]
        s0, s1 = depths.seg0 + shift, depths.seg1 + shift
        a, b = depths.pair_a, depths.pair_b
        dist = segment_distance_ref(s0[:, a], s1[:, a], s0[:, b], s1[:, b])
        want = np.maximum(radius[a] + radius[b] - dist, 0.0)
        np.testing.assert_allclose(got[k], want, atol=FLOAT32_M)
    assert (got > 0).any() and (got == 0).any()  # the random shifts both part and overlap pairs


def test_duo_walkers_are_parted_smoothly_and_only_where_they_meet(duo):
    roots = [m.root_pos_w.copy() for m in duo.characters]
    cfg = SeparationCfg()
    out, report = separate_characters(duo, cfg, DEVICE)
    for m, r in zip(duo.characters, roots):  # the input is untouched
        np.testing.assert_array_equal(m.root_pos_w, r)
    before = analyze(duo, device=DEVICE).summary.inter_penetration_max_m
    after = analyze(out, device=DEVICE).summary.inter_penetration_max_m  # the analysis' own FK and kernels
    assert before > 0.10
    assert after <= cfg.tolerance_m + 1e-4
    assert report.to_json()["inter_depth_after_max_m"] == pytest.approx(after, abs=1e-4)
    moved = np.linalg.norm(report.offsets_m, axis=-1)  # [T, M]
    assert moved.max() > 0.05  # the walkers had to move to part
    assert moved[0].max() < 1e-3 and moved[-1].max() < 1e-3  # far from the crossing they walk where they did
    speed = np.linalg.norm(np.diff(report.offsets_m, axis=0), axis=-1).max() * duo.fps
    assert speed < 0.4  # a change of path, not a jump
    for m_in, m_out, off in zip(duo.characters, out.characters, np.moveaxis(report.offsets_m, 1, 0)):
        np.testing.assert_allclose(m_out.root_pos_w[:, :2] - m_in.root_pos_w[:, :2], off, atol=1e-12)
        np.testing.assert_array_equal(m_out.root_pos_w[:, 2], m_in.root_pos_w[:, 2])
        np.testing.assert_array_equal(m_out.joint_rot_b, m_in.joint_rot_b)
    assert out.meta["separated"]["frames_moved_1cm"] > 0


def test_clear_clip_and_single_character_come_back_as_they_are():
    clear = make_duo_clip(CleanDuoConfig())
    out, report = separate_characters(clear, SeparationCfg(), DEVICE)
    assert out is clear and report.iterations == 0 and not report.offsets_m.any()
    solo = Clip(clear.fps, [clear.characters[0].copy()], "solo")
    out, report = separate_characters(solo, SeparationCfg(), DEVICE)
    assert out is solo and not report.offsets_m.any()


def test_three_characters_are_all_parted(duo):
    third = duo.characters[0].copy()
    third.name = "WalkerC"
    third.root_pos_w = third.root_pos_w + np.array([0.0, 0.25, 0.0])  # beside A, arms into A's
    crowd = Clip(duo.fps, [m.copy() for m in duo.characters] + [third], "crowd")
    before = analyze(crowd, device=DEVICE).summary.inter_penetration_max_m
    cfg = SeparationCfg()
    out, report = separate_characters(crowd, cfg, DEVICE)
    assert report.offsets_m.shape == (crowd.frames, 3, 2)
    assert before > 0.10
    assert analyze(out, device=DEVICE).summary.inter_penetration_max_m <= cfg.tolerance_m + 1e-4


@pytest.mark.slow
def test_clean_command_trains_on_the_parted_reference(tmp_path):
    """`warpclean clean` with `[separation] enabled = true` in its --config: the reference the run keeps is the parted
    one, the result says by how much, the refined clip is analysable; the input file is not touched."""
    from warpclean.cli import main
    from warpclean.io.usd_clip import load_clip, save_clip

    clip_path, out, run = tmp_path / "duo.usda", tmp_path / "duo_refined.usda", tmp_path / "run"
    save_clip(make_duo_clip(), clip_path)
    data = clip_path.read_bytes()
    config = tmp_path / "separate.toml"
    config.write_text("[separation]\nenabled = true\n")
    assert main(["clean", "--usd", str(clip_path), "-o", str(out), "--device", "cpu", "--num-envs", "2",
                 "--max-iterations", "1", "--run-dir", str(run), "--quiet", "--from-scratch",
                 "--config", str(config)]) == 0
    assert clip_path.read_bytes() == data
    tolerance = SeparationCfg().tolerance_m  # the command's: the default

    result = json.loads((run / "result.json").read_text())
    sep = result["separation"]
    assert sep["inter_depth_before_max_m"] > 0.10 and sep["inter_depth_after_max_m"] <= tolerance + 1e-4
    assert result["config"]["separation"]["enabled"] is True
    assert result["config"]["separation"]["tolerance_m"] == tolerance
    kept = load_clip(run / "reference.usdc")  # what the policy observed: the parted walkers
    assert analyze(kept, device=DEVICE).summary.inter_penetration_max_m <= tolerance + 1e-4
    refined = load_clip(out)
    assert refined.frames == 120 and len(refined.characters) == 2
