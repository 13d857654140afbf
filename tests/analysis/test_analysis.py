"""analyze() end to end: the pair list, clips with known penetration (self and between two characters), the JSON
layout, plots, and the `warpclean analyze` command."""

import dataclasses
import json

import numpy as np
import pytest

import warpclean
from warpclean import HUMANOID, quat
from warpclean.analysis.artifacts import AnalysisConfig, analyze, build_pairs
from warpclean.analysis.plots import PLOT_FILES, find_peaks, write_plots
from warpclean.analysis.report import PER_FRAME_KEYS, SUMMARY_KEYS
from warpclean.clip import CharacterMotion, Clip, identity_rotations

HAND_Y = 0.18311 + 0.274788 + 0.258947  # m: hand centre from the pelvis along Y in the T-pose


def t_pose(name, t, root=(0.0, 0.0, 1.0)):
    return CharacterMotion(name, np.tile(np.asarray(root, float), (t, 1)), quat.identity((t,)),
                           identity_rotations(t, HUMANOID.body_count))


def arm_through_chest(t=20):
    """Right shoulder turned 180 degrees about Z from frame 10: the right forearm and hand come to lie along the
    left upper arm's axis (same line, x = -0.024, z = 0.48 above the pelvis), so rho = 0.04 + 0.045 exactly."""
    m = t_pose("a", t)
    m.joint_rot_b[10:, HUMANOID.body_index("right_upper_arm")] = quat.from_axis_angle([0.0, 0.0, 1.0], np.pi)
    return Clip(30.0, [m], name="arm")


def two_hands(t=12, overlap=0.03):
    """Two T-posed characters side by side along Y, a's left hand overlapping b's right hand by `overlap`."""
    gap = 2 * HAND_Y + 0.08 - overlap
    return Clip(30.0, [t_pose("a", t), t_pose("b", t, (0.0, gap, 1.0))], name="duo")


def pair_key(name):
    return tuple(name)


def test_pair_list_is_sane():
    pairs = build_pairs([("a", HUMANOID)])
    active = {pair_key(n) for n in pairs.names}
    excluded = {pair_key(e["pair"]): e["reason"] for e in pairs.excluded}
    assert pairs.group_start.tolist() == [0, pairs.count]  # one character: one self group, no inter group
    for side in ("left", "right"):
        assert excluded[("a", "pelvis", "a", f"{side}_thigh")] == "adjacent"
        assert ("a", "pelvis", "a", f"{side}_thigh") not in active
        assert ("a", f"{side}_thigh", "a", f"{side}_hand") in active or ("a", f"{side}_hand", "a",
                                                                          f"{side}_thigh") in active
    assert ("a", "right_thigh", "a", "left_thigh") in active
    assert ("a", "torso", "a", "right_lower_arm") in active  # clavicles and torso sphere vs the forearm
    # nothing of our humanoid overlaps in its T-pose beyond the bodies a joint joins
    assert all(e["reason"] == "adjacent" for e in pairs.excluded)
    assert len(pairs.excluded) == 27 and pairs.count == 122
    # no pair twice, no shape paired with its own body
    assert len(set(zip(pairs.a.tolist(), pairs.b.tolist()))) == pairs.count
    assert all(n[1] != n[3] for n in pairs.names)


def test_pairs_overlapping_at_rest_are_excluded_and_listed():
    # a character with a huge head: the head sphere (r 0.25) reaches both upper arms in the T-pose
    bodies = list(HUMANOID.bodies)
    h = HUMANOID.body_index("head")
    bodies[h] = dataclasses.replace(bodies[h], shapes=(dataclasses.replace(bodies[h].shapes[0], radius=0.25),))
    bighead = dataclasses.replace(HUMANOID, bodies=tuple(bodies))
    pairs = build_pairs([("a", bighead)])
    rest = sorted(tuple(e["pair"]) for e in pairs.excluded if e["reason"] == "rest_overlap")
    assert rest == [("a", "head", "a", "left_upper_arm"), ("a", "head", "a", "right_upper_arm")]
    assert pairs.count == 120
    assert not any(tuple(n) in rest for n in pairs.names)


def test_arm_through_chest_gives_expected_depth(device):
    rep = analyze(arm_through_chest(), device)
    rho = rep.self_penetration_m[:, 0]
    np.testing.assert_allclose(rho[:10], 0.0, atol=1e-6)
    np.testing.assert_allclose(rho[10:], 0.085, atol=1e-5)
    worst = {tuple(rep.pair_name(int(p))[1::2]) for p in rep.self_worst_pair[10:, 0]}
    assert worst <= {("right_lower_arm", "left_upper_arm"), ("left_upper_arm", "right_lower_arm"),
                     ("left_upper_arm", "right_hand"), ("right_hand", "left_upper_arm")}
    assert (rep.self_worst_pair[:10, 0] == -1).all()
    s = rep.summary
    assert s.self_penetration_max_m == pytest.approx(0.085, abs=1e-5)
    assert s.self_penetration_frames == 10
    assert s.self_penetration_mean_m == pytest.approx(0.0425, abs=1e-5)
    assert s.inter_penetration_max_m is None


def test_two_characters_inter_penetration(device):
    rep = analyze(two_hands(), device)
    assert rep.characters == ["a", "b"]
    np.testing.assert_allclose(rep.inter_penetration_m, 0.03, atol=1e-5)
    np.testing.assert_allclose(rep.self_penetration_m, 0.0, atol=1e-6)
    assert {tuple(rep.pair_name(int(p))) for p in rep.inter_worst_pair} == {("a", "left_hand", "b", "right_hand")}
    assert rep.summary.inter_penetration_max_m == pytest.approx(0.03, abs=1e-5)
    # apart by 10 cm more: nothing touches
    far = analyze(two_hands(overlap=-0.1), device)
    assert far.summary.inter_penetration_max_m == 0.0 and (far.inter_worst_pair == -1).all()


def test_launch_modes_agree(device):
    rng = np.random.default_rng(123)
    t = 40
    clip = two_hands(t)
    for m in clip.characters:
        m.joint_rot_b[:] = quat.from_rotvec(rng.normal(scale=0.7, size=m.joint_rot_b.shape[:-1] + (3,)))
    a = analyze(clip, device, AnalysisConfig(penetration_launch="fused"))
    b = analyze(clip, device, AnalysisConfig(penetration_launch="pairs"))
    assert a.self_penetration_m.max() > 0.01
    np.testing.assert_array_equal(a.self_penetration_m, b.self_penetration_m)
    np.testing.assert_array_equal(a.inter_penetration_m, b.inter_penetration_m)
    np.testing.assert_array_equal(a.self_worst_pair, b.self_worst_pair)


def test_json_has_exactly_the_issue_keys(tmp_path):
    rep = analyze(two_hands(), "cpu")
    d = rep.to_json()
    assert set(d) == {"clip", "fps", "frames", "characters", "excluded_pairs", "summary", "per_frame",
                      "props"}  # issue 6: the props entry, [] without props
    assert list(d["summary"]) == list(SUMMARY_KEYS)
    assert set(d["per_frame"]) == set(PER_FRAME_KEYS)
    pf = d["per_frame"]
    assert set(pf["self_penetration_m"]) == {"a", "b"} and len(pf["self_penetration_m"]["a"]) == d["frames"]
    assert len(pf["inter_penetration_m"]) == d["frames"]
    assert pf["worst_pair"]["inter"][0] == ["a", "left_hand", "b", "right_hand"]
    assert pf["worst_pair"]["self"]["b"][0] is None
    assert set(pf["foot_stance"]["a"]) == {"right_foot", "left_foot"}
    assert set(d["excluded_pairs"][0]) == {"pair", "shapes", "reason"}
    path = tmp_path / "r.json"
    rep.write_json(path)
    assert json.loads(path.read_text()) == json.loads(json.dumps(d))
    with pytest.raises(warpclean.InputError):
        rep.write_json(path)
    one = analyze(arm_through_chest(), "cpu").to_json()
    assert one["summary"]["inter_penetration_max_m"] is None and one["per_frame"]["inter_penetration_m"] is None
    assert one["per_frame"]["worst_pair"]["inter"] is None


@pytest.mark.slow
def test_peaks_and_plots(tmp_path):
    y = np.zeros(100)
    y[[10, 12, 50, 80]] = [0.05, 0.04, 0.02, 0.005]
    assert find_peaks(y, 0.01, 5) == [10, 50]
    rep = analyze(two_hands(), "cpu")
    written = write_plots(rep, tmp_path / "plots")
    assert [p.name for p in written] == list(PLOT_FILES)
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000
    with pytest.raises(warpclean.InputError):
        write_plots(rep, tmp_path / "plots")
    write_plots(rep, tmp_path / "plots", force=True)


@pytest.mark.slow
def test_analyze_command(tmp_path, capsys, monkeypatch):
    usd_clip = pytest.importorskip("warpclean.io.usd_clip")
    from warpclean import cli
    from warpclean.cli import main

    monkeypatch.setattr(cli, "COMMANDS", ["analyze"])  # only this command, whatever state the others are in

    clip_path = tmp_path / "arm.usda"
    usd_clip.save_clip(arm_through_chest(), clip_path)
    report, plots = tmp_path / "report.json", tmp_path / "plots"
    assert main(["analyze", str(clip_path), "--json", str(report), "--plots", str(plots), "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    assert "self-penetration max" in out and "8.50 cm" in out
    d = json.loads(report.read_text())
    assert d["summary"]["self_penetration_max_m"] == pytest.approx(0.085, abs=1e-5)
    assert sorted(p.name for p in plots.iterdir()) == sorted(PLOT_FILES)
    # existing outputs are refused without --force, and left as they were
    before = report.read_bytes()
    assert main(["analyze", str(clip_path), "--json", str(report)]) == 2
    assert report.read_bytes() == before and "--force" in capsys.readouterr().err
    assert main(["analyze", str(clip_path), "--json", str(report), "--force", "--device", "cpu"]) == 0
    # a missing clip: one line, exit 2, nothing written
    assert main(["analyze", str(tmp_path / "nope.usda"), "--json", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.usda" in err[0]
    assert not (tmp_path / "x.json").exists()
    assert main(["analyze", str(clip_path), "--device", "cuda:7"]) == 2
