"""Artifact injection (`warpclean corrupt`): each artifact shows up in the analysis as asked, meta records it, the
input is untouched, same seed same output; the leg IK against forward kinematics; MPJPE against NumPy by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

import warpclean
from conftest import DEEPMIMIC, skip_without_shared
from warpclean import quat
from warpclean.analysis.artifacts import analyze
from warpclean.analysis.mpjpe import clip_mpjpe, mpjpe, per_body_error, per_body_mpjpe, per_character_mpjpe
from warpclean.edit.corrupt import CorruptConfig, corrupt_clip, gaussian_lowpass
from warpclean.edit.leg_ik import leg_ik
from warpclean.demos.step_reach import CleanDemoConfig, make_demo_clip
from warpclean.kinematics import body_transforms

WALK = DEEPMIMIC / "humanoid3d_walk.txt"


@pytest.fixture(scope="module")
def demo():
    return make_demo_clip(CleanDemoConfig())


@pytest.fixture(scope="module")
def walk():
    skip_without_shared(WALK)
    from warpclean.io.deepmimic import load_deepmimic

    return load_deepmimic(WALK)


def same(a, b) -> bool:
    return all(np.array_equal(getattr(x, k), getattr(y, k)) for x, y in zip(a.characters, b.characters)
               for k in ("root_pos_w", "root_rot_w", "joint_rot_b"))


def check_artifact(clip, kind: str, value: float, device="cpu"):
    """Corrupt with one artifact, check the analysis shows it, the input is untouched and meta records it."""
    keep = clip.copy()
    cfg = CorruptConfig(**{kind: value}, device=device)
    bad = corrupt_clip(clip, cfg)
    assert same(clip, keep), "the input clip was modified"
    before, after = analyze(clip, device).summary, analyze(bad, device).summary
    rec = bad.meta["corruptions"]
    name = {"arm_penetration_m": "arm_penetration", "slide_m_s": "slide", "root_drift_m_s": "root_drift",
            "smooth_root_s": "smooth_root",
            "float_m": "float", "sink_m": "sink", "jitter_rad": "jitter", "pop_m": "pops"}[kind]
    assert rec["order"] == [name] and rec["seed"] == 0 and rec["config"][kind] == value
    per_char = rec["artifacts"][name]["Performer"]
    assert per_char["frames"], "no frame was affected"
    json.dumps(rec)  # meta must survive the USD clip format (JSON)
    return bad, before, after, per_char


def test_float_on_demo(demo):
    _, before, after, rec = check_artifact(demo, "float_m", 0.05)
    assert after.floating_mm == pytest.approx(45.0, abs=0.5)  # PhysDiff's floating: M minus its 5 mm tolerance
    assert rec["frames"] == [[0, demo.frames]] and rec["height_m"] == 0.05


def test_float_on_walk(walk):
    # on the walk the feet are not all on the ground: floating = M - 5 mm + the clean clip's mean lowest point
    bad, _, after, _ = check_artifact(walk, "float_m", 0.05)
    low = analyze(walk, "cpu").lowest_point_m.mean()
    assert after.floating_mm == pytest.approx((0.05 - 0.005 + low) * 1000.0, abs=0.5)


@pytest.mark.parametrize("which", ["demo", "walk"])
def test_smooth_root_lowers_height_variance(which, request):
    clip = request.getfixturevalue(which)
    bad, before, after, _ = check_artifact(clip, "smooth_root_s", 0.5)
    z0, z1 = clip.characters[0].root_pos_w[:, 2], bad.characters[0].root_pos_w[:, 2]
    assert z1.var() < 0.8 * z0.var()
    assert abs(z1.mean() - z0.mean()) < 0.01  # a low-pass, not a shift
    np.testing.assert_array_equal(bad.characters[0].root_pos_w[:, :2], clip.characters[0].root_pos_w[:, :2])
    if which == "walk":  # the walk's bounce (two steps a cycle, ~3 Hz) is mostly gone at 0.5 s
        assert z1.std() < 0.3 * z0.std()


def test_gaussian_lowpass_reference():
    rng = np.random.default_rng(123)
    x = rng.normal(size=40)
    sigma = 2.5
    y = gaussian_lowpass(x, sigma)
    # float64 reference: explicit weighted sum with mirrored indices
    r = int(np.ceil(3 * sigma))
    ref = np.zeros_like(x)
    for i in range(x.size):
        idx = np.arange(i - r, i + r + 1)
        idx = np.where(idx < 0, -idx - 1, idx)
        idx = np.where(idx >= x.size, 2 * x.size - idx - 1, idx)
        w = np.exp(-0.5 * ((np.arange(-r, r + 1)) / sigma) ** 2)
        ref[i] = np.sum(w * x[idx]) / w.sum()
    np.testing.assert_allclose(y, ref, atol=1e-12)
    np.testing.assert_allclose(gaussian_lowpass(np.full(10, 3.0), 4.0), 3.0, atol=1e-12)


@pytest.mark.parametrize("which", ["demo", "walk"])
def test_slide_raises_skate_by_about_v(which, request):
    clip = request.getfixturevalue(which)
    v = 0.3
    bad, before, after, rec = check_artifact(clip, "slide_m_s", v)
    rise = after.foot_skate_m_s - before.foot_skate_m_s
    assert 0.7 * v < rise < 1.3 * v
    m0, m1 = clip.characters[0], bad.characters[0]
    # the body moves as captured: root and upper body untouched, only the legs are re-solved
    np.testing.assert_array_equal(m1.root_pos_w, m0.root_pos_w)
    legs = [m0.character.body_index(n) for n in ("right_thigh", "right_shin", "right_foot", "left_thigh",
                                                   "left_shin", "left_foot")]
    others = [b for b in range(m0.character.body_count) if b not in legs]
    np.testing.assert_array_equal(m1.joint_rot_b[:, others], m0.joint_rot_b[:, others])
    # feet keep their height (the floor contact, and so the stances, stay as they were)
    assert abs(after.floating_mm - before.floating_mm) < 0.5 and abs(after.ground_penetration_mm) < 0.5 + \
        before.ground_penetration_mm
    for foot in ("right_foot", "left_foot"):
        assert rec["feet"][foot]["stances"] and rec["feet"][foot]["max_ik_residual_m"] < 0.002


def test_leg_ik_against_forward_kinematics(demo):
    rng = np.random.default_rng(123)
    motion = demo.characters[0].copy()
    ch = motion.character
    foot = ch.body_index("left_foot")
    pos0, rot0 = body_transforms(motion, "cpu")
    # zero offset: the pose comes back (float64 maths, to rounding)
    keep = motion.joint_rot_b.copy()
    assert leg_ik(motion, foot, np.zeros((motion.frames, 3))).max() < 1e-9
    np.testing.assert_allclose(np.abs(np.sum(motion.joint_rot_b * keep, -1)), 1.0, atol=1e-9)
    # a reachable random offset moves the ankle by exactly that, with the hip in place and the foot's world rotation
    off = rng.uniform(-0.06, 0.06, (motion.frames, 3))
    off[:, 2] = 0.0
    assert leg_ik(motion, foot, off).max() < 1e-9
    pos1, rot1 = body_transforms(motion, "cpu")  # float32 FK on device: tolerance 1e-5 m
    np.testing.assert_allclose(pos1[:, foot], pos0[:, foot] + off, atol=2e-5)
    np.testing.assert_allclose(pos1[:, ch.body_index("left_thigh")], pos0[:, ch.body_index("left_thigh")], atol=1e-5)
    np.testing.assert_allclose(np.abs(np.sum(rot1[:, foot] * rot0[:, foot], -1)), 1.0, atol=1e-5)
    # the knee stays a hinge about its axis
    knee = motion.joint_rot_b[:, ch.body_index("left_shin")]
    np.testing.assert_allclose(knee[:, [0, 2]], 0.0, atol=1e-12)


@pytest.mark.parametrize("which", ["demo", "walk"])
def test_arm_penetration_depth(which, request, device):
    clip = request.getfixturevalue(which)
    m = 0.05
    bad, before, after, rec = check_artifact(clip, "arm_penetration_m", m, device)
    assert before.self_penetration_max_m < 0.005
    assert 0.5 * m <= after.self_penetration_max_m <= 1.3 * m
    measured = bad.meta["corruptions"]["measured"]["after"]
    assert measured["self_penetration_max_m"] == pytest.approx(after.self_penetration_max_m, abs=1e-6)
    if which == "walk":  # the arms hang by the body all along: the requested depth within 30 % on the frames
        assert measured["self_penetration_mean_on_arm_frames_m"] == pytest.approx(m, rel=0.3)
    # only the shoulders move
    m0, m1 = clip.characters[0], bad.characters[0]
    moved = np.flatnonzero(np.any(np.abs(np.abs(np.sum(m0.joint_rot_b * m1.joint_rot_b, -1)) - 1) > 1e-9, axis=0))
    assert set(moved) <= {m0.character.body_index("right_upper_arm"), m0.character.body_index("left_upper_arm")}
    assert set(rec["arms"]) == {"right", "left"} and any(a["frames"] for a in rec["arms"].values())


def test_jitter_is_seeded_and_keeps_hinges(demo):
    bad, before, after, rec = check_artifact(demo, "jitter_rad", 0.02)
    assert after.jitter_m_s2 > 3 * before.jitter_m_s2
    again = corrupt_clip(demo, CorruptConfig(jitter_rad=0.02, device="cpu"))
    other = corrupt_clip(demo, CorruptConfig(jitter_rad=0.02, seed=1, device="cpu"))
    assert same(bad, again) and not same(bad, other)
    ch = demo.characters[0].character
    # noise per joint and frame, of the asked std (rotation-vector components of q0^-1 q1)
    q0, q1 = demo.characters[0].joint_rot_b, bad.characters[0].joint_rot_b
    sph = [b for b, body in enumerate(ch.bodies) if body.joint.kind == "spherical"]
    noise = quat.to_rotvec(quat.mul(quat.conj(q0[:, sph]), q1[:, sph]))
    assert noise.std() == pytest.approx(0.02, rel=0.1)
    for b, body in enumerate(ch.bodies):
        if body.joint.kind == "revolute":  # still a rotation about the hinge axis
            axis = np.asarray(body.joint.axis)
            np.testing.assert_allclose(np.cross(q1[:, b, :3], axis), 0.0, atol=1e-12)
        if body.joint.kind == "fixed":
            np.testing.assert_array_equal(q1[:, b], q0[:, b])


def test_sink_puts_the_feet_under_the_floor(demo):
    bad, _, after, rec = check_artifact(demo, "sink_m", 0.08)
    np.testing.assert_allclose(analyze(bad, "cpu").lowest_point_m, analyze(demo, "cpu").lowest_point_m - 0.08,
                               atol=1e-6)
    assert after.ground_penetration_mm == pytest.approx(75.0, abs=0.5)  # PhysDiff's: depth minus its 5 mm
    assert rec["frames"] == [[0, demo.frames]] and rec["depth_m"] == 0.08


def test_root_drift_slides_the_whole_body_and_its_planted_feet(demo):
    bad, before, after, rec = check_artifact(demo, "root_drift_m_s", 0.3)
    m0, m1 = demo.characters[0], bad.characters[0]
    heading = quat.rotate(m0.root_rot_w[0], np.array([1.0, 0.0, 0.0]))[:2]
    heading /= np.linalg.norm(heading)
    t = np.arange(demo.frames) / demo.fps
    np.testing.assert_allclose(m1.root_pos_w[:, :2] - m0.root_pos_w[:, :2], 0.3 * t[:, None] * heading, atol=1e-9)
    np.testing.assert_array_equal(m1.root_pos_w[:, 2], m0.root_pos_w[:, 2])
    np.testing.assert_array_equal(m1.joint_rot_b, m0.joint_rot_b)  # the pose itself is the capture's
    assert rec["frames"] == [[0, demo.frames]] and rec["total_m"] == pytest.approx(0.3 * t[-1])
    # every planted foot now moves with the root: the skate rises by about the drift's speed
    assert after.foot_skate_m_s == pytest.approx(before.foot_skate_m_s + 0.3, abs=0.06)


def test_pops_are_found_where_they_were_put(demo):
    bad, before, after, rec = check_artifact(demo, "pop_m", 0.6)
    runs = rec["frames"]
    assert len(runs) == 2 and all(1 <= e - s <= 2 for s, e in runs)  # a 4-s clip: one glitch per 2 s
    put = sorted(f for s, e in runs for f in range(s, e))
    assert before.pop_frames == 0 and after.pop_frames == len(put)
    assert np.flatnonzero(analyze(bad, "cpu").pop_flags()[:, 0]).tolist() == put
    moved = np.linalg.norm(bad.characters[0].root_pos_w - demo.characters[0].root_pos_w, axis=1)
    np.testing.assert_allclose(moved[put], 0.6, atol=1e-9)
    assert np.count_nonzero(moved) == len(put)
    assert same(bad, corrupt_clip(demo, CorruptConfig(pop_m=0.6, device="cpu")))  # seeded


def test_all_artifacts_together_on_walk(walk):
    cfg = CorruptConfig(arm_penetration_m=0.05, slide_m_s=0.3, smooth_root_s=0.5, float_m=0.05, jitter_rad=0.01,
                        seed=7, device="cpu")
    bad = corrupt_clip(walk, cfg)
    again = corrupt_clip(walk, cfg)
    assert same(bad, again)
    rec = bad.meta["corruptions"]
    assert rec["order"] == ["arm_penetration", "slide", "smooth_root", "float", "jitter"] and rec["seed"] == 7
    b, a = rec["measured"]["before"], rec["measured"]["after"]
    assert a["self_penetration_max_m"] > 0.025 and a["floating_mm"] > b["floating_mm"] + 30
    assert a["jitter_m_s2"] > b["jitter_m_s2"]
    assert bad.meta["loop"] == walk.meta["loop"]  # the input's meta is kept


def test_bad_values_are_refused(demo):
    for kw in ({"float_m": -0.01}, {"slide_m_s": float("nan")}, {"root_drift_m_s": -0.3}, {"jitter_rad": float("inf")}, {"sink_m": -0.1},
               {"pop_m": 0.5, "pop_every_s": 0.0}, {}):
        with pytest.raises(warpclean.InputError):
            corrupt_clip(demo, CorruptConfig(**kw))


def test_corrupt_command(tmp_path, capsys, monkeypatch, demo):
    from warpclean import cli
    from warpclean.io.usd_clip import load_clip, save_clip

    monkeypatch.setattr(cli, "COMMANDS", ["corrupt"])
    src, out = tmp_path / "clean.usda", tmp_path / "bad.usda"
    save_clip(demo, src)
    src_bytes = src.read_bytes()
    argv = ["corrupt", str(src), "-o", str(out), "--float", "0.05", "--jitter", "0.01", "--seed", "3",
            "--device", "cpu"]
    assert cli.main(argv) == 0
    assert "float, jitter (seed 3)" in capsys.readouterr().out
    both = tmp_path / "glitched.usda"
    assert cli.main(["corrupt", str(src), "-o", str(both), "--sink", "0.03", "--pop", "0.5", "--device", "cpu"]) == 0
    assert "sink, pops (seed 0)" in capsys.readouterr().out and load_clip(both).meta["corruptions"]["artifacts"]
    assert src.read_bytes() == src_bytes
    bad = load_clip(out)
    rec = bad.meta["corruptions"]
    assert rec["order"] == ["float", "jitter"] and rec["seed"] == 3
    np.testing.assert_allclose(bad.characters[0].root_pos_w[:, 2], demo.characters[0].root_pos_w[:, 2] + 0.05,
                               atol=1e-6)
    assert 40.0 < analyze(bad, "cpu").summary.floating_mm < 46.0  # 45 mm, less where the ankle noise dips a toe
    # existing output refused without --force, left as it was; accepted with it
    out_bytes = out.read_bytes()
    assert cli.main(argv) == 2 and out.read_bytes() == out_bytes
    assert "--force" in capsys.readouterr().err
    assert cli.main(argv + ["--force"]) == 0
    # bad values, no artifact, a missing input: one line naming the problem, exit 2, nothing written
    for extra in (["--slide", "-0.3"], ["--float", "nan"], [], ["--device", "cuda:7", "--float", "0.1"]):
        target = tmp_path / "never.usda"
        assert cli.main(["corrupt", str(src), "-o", str(target), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("warpclean corrupt:"), err
        assert not target.exists()
    assert cli.main(["corrupt", str(tmp_path / "nope.usda"), "-o", str(tmp_path / "x.usda"), "--float", "0.1"]) == 2
    assert "nope.usda" in capsys.readouterr().err


def test_mpjpe_by_hand():
    rng = np.random.default_rng(123)
    ref = rng.normal(size=(5, 4, 3))
    pos = ref.copy()
    pos[2, 1] += [0.3, 0.4, 0.0]  # one joint off by 0.5 m in one frame of 5 x 4 joints
    assert mpjpe(pos, ref) == pytest.approx(0.5 / 20)
    assert mpjpe(pos, ref, root_relative=True) == pytest.approx(0.5 / 15)  # root left out: 5 x 3 joints
    shifted = ref + np.array([1.0, -2.0, 0.5])  # a pure translation: global = its length, root-relative = 0
    assert mpjpe(shifted, ref) == pytest.approx(np.sqrt(5.25))
    assert mpjpe(shifted, ref, root_relative=True) == pytest.approx(0.0, abs=1e-12)
    # float64 reference of the general case, joint by joint
    pos, ref2 = rng.normal(size=(6, 4, 3)), rng.normal(size=(6, 4, 3))
    expect = np.mean([np.linalg.norm((pos[t, j] - pos[t, 0]) - (ref2[t, j] - ref2[t, 0]))
                      for t in range(6) for j in range(1, 4)])
    assert mpjpe(pos, ref2, root_relative=True) == pytest.approx(expect, rel=1e-12)
    assert mpjpe(pos, ref2) == pytest.approx(np.mean(np.linalg.norm(pos - ref2, axis=-1)), rel=1e-12)
    with pytest.raises(ValueError):
        mpjpe(pos, ref)


def test_clip_mpjpe(demo):
    moved = demo.copy()
    moved.characters[0].root_pos_w = moved.characters[0].root_pos_w + np.array([0.0, 0.0, 0.05])
    r = clip_mpjpe(moved, demo, "cpu")
    assert r["global_m"] == pytest.approx(0.05, abs=1e-5) and r["root_relative_m"] == pytest.approx(0.0, abs=1e-5)
    assert clip_mpjpe(demo, demo, "cpu") == {"global_m": 0.0, "root_relative_m": 0.0}
    short = demo.copy()
    short.characters[0] = type(demo.characters[0])("Performer", demo.characters[0].root_pos_w[:10],
                                                   demo.characters[0].root_rot_w[:10],
                                                   demo.characters[0].joint_rot_b[:10])
    with pytest.raises(warpclean.InputError):
        clip_mpjpe(short, demo)


def test_per_body_error_against_a_loop():
    rng = np.random.default_rng(3)
    pos, ref = rng.normal(size=(7, 5, 3)), rng.normal(size=(7, 5, 3))
    got = per_body_error(pos, ref)
    for j in range(5):
        expect = np.mean([np.linalg.norm((pos[t, j] - pos[t, 0]) - (ref[t, j] - ref[t, 0])) for t in range(7)])
        assert got[j] == pytest.approx(expect, rel=1e-12)
    assert got[0] == 0.0 and got[1:].mean() == pytest.approx(mpjpe(pos, ref, root_relative=True), rel=1e-12)


def test_per_body_mpjpe_names_the_moved_limb(demo):
    """The corrupted arm's bodies carry the error, the legs none (the arm artifact moves the arms only)."""
    bad = corrupt_clip(demo, CorruptConfig(arm_penetration_m=0.05))
    per = per_body_mpjpe(bad, demo, "cpu")["Performer"]
    assert "pelvis" not in per and len(per) == len(demo.characters[0].character.bodies) - 1
    assert max(per[b] for b in per if "thigh" in b or "shin" in b or "foot" in b) < 1e-9
    assert max(per[b] for b in per if "lower_arm" in b or "hand" in b) > 0.01
    assert np.mean(list(per.values())) == pytest.approx(clip_mpjpe(bad, demo, "cpu")["root_relative_m"], rel=1e-9)


def test_per_character_mpjpe_keeps_the_characters_apart():
    from warpclean.demos.duo import make_duo_clip

    duo = make_duo_clip()
    moved = duo.copy()
    moved.characters[1].root_pos_w = moved.characters[1].root_pos_w + np.array([0.1, 0.0, 0.0])
    per = per_character_mpjpe(moved, duo, "cpu")
    a, b = (m.name for m in duo.characters)
    assert list(per) == [a, b]
    assert per[a]["global_m"] == pytest.approx(0.0, abs=1e-6)
    assert per[b]["global_m"] == pytest.approx(0.1, abs=1e-5)
    assert per[b]["root_relative_m"] == pytest.approx(0.0, abs=1e-5)
    assert clip_mpjpe(moved, duo, "cpu")["global_m"] == pytest.approx(0.05, abs=1e-5)  # the mean over characters
