"""Clips with several characters: compose (placement against NumPy, time shift, rate, names), the duo demo, the
analysis of a two-character clip, multi-source import, check_characters, and the commands with bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import DEEPMIMIC, needs_shared

from warpclean import quat
from warpclean.analysis.artifacts import analyze
from warpclean.character import HUMANOID
from warpclean.cli import main
from warpclean.clip import CharacterMotion, Clip, Prop
from warpclean.edit.compose import (Placement, check_characters, compose_clips, import_sources, parse_shift,
                               place_motion, placements_from_args, unique_names, yaw_quaternion)
from warpclean.demos.step_reach import DemoConfig, make_demo_clip
from warpclean.demos.duo import NAMES, CleanDuoConfig, DuoConfig, make_duo_clip
from warpclean.retime import resample
from warpclean.errors import InputError
from warpclean.io.importers import export_bvh, import_motion
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.kinematics import body_transforms

TOL = 1e-9  # float64 host maths
TOL_FK = 2e-5  # m, float32 forward kinematics on device
TOL_USD = 2e-5  # float32 rotations in the USD file (positions keep float64)


def _random_motion(rng, frames: int, name: str = "Performer") -> CharacterMotion:
    nb = HUMANOID.body_count
    joint = quat.normalize(rng.normal(size=(frames, nb, 4)))
    joint[:, 0] = quat.identity((frames,))
    return CharacterMotion(name, rng.uniform(-2, 2, (frames, 3)), quat.normalize(rng.normal(size=(frames, 4))), joint)


def _rz(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def demo() -> Clip:
    return make_demo_clip()


@pytest.fixture(scope="module")
def duo() -> Clip:
    return make_duo_clip()


@pytest.fixture(scope="module")
def duo_report(duo):
    return analyze(duo, "cpu")


# ------------------------------------------------------------------------------------------------ placement


def test_place_motion_against_numpy(device):
    rng = np.random.default_rng(123)
    m = _random_motion(rng, 20)
    offset, yaw = np.array([1.2, -0.4, 0.05]), 137.0
    out = place_motion(m, offset, yaw, "Moved")
    rz = _rz(yaw)
    assert out.name == "Moved" and m.name == "Performer"
    assert np.abs(out.root_pos_w - (m.root_pos_w @ rz.T + offset)).max() < TOL
    assert np.abs(quat.to_matrix(out.root_rot_w) - rz @ quat.to_matrix(m.root_rot_w)).max() < TOL
    assert np.array_equal(out.joint_rot_b, m.joint_rot_b)  # local rotations untouched
    # every body moves rigidly with the root: FK of the placed motion = Rz (FK of the original) + offset
    pos0, rot0 = body_transforms(m, device)
    pos1, rot1 = body_transforms(out, device)
    assert np.abs(pos1 - (pos0 @ rz.T + offset)).max() < TOL_FK
    assert np.abs(quat.to_matrix(rot1) - rz @ quat.to_matrix(rot0)).max() < TOL_FK


def test_compose_offsets_yaw_shift_and_hold(demo):
    rng = np.random.default_rng(123)
    a = Clip(30.0, [_random_motion(rng, 30)], "a")
    b = Clip(30.0, [_random_motion(rng, 20)], "b")
    pls = [Placement(), Placement((0.5, 1.0, 0.0), 90.0, 0.5)]  # b starts 15 frames later
    out = compose_clips([a, b], pls)
    assert out.frames == 35 and [m.name for m in out.characters] == ["Performer_1", "Performer_2"]
    ma, mb = out.characters
    # a: frames 0..29, then its last pose held
    assert np.array_equal(ma.root_pos_w[:30], a.characters[0].root_pos_w)
    assert np.array_equal(ma.joint_rot_b[30:], np.repeat(a.characters[0].joint_rot_b[-1:], 5, axis=0))
    # b: first pose held for 15 frames, then its frames placed by Rz(90) + offset
    src = b.characters[0]
    expect = src.root_pos_w @ _rz(90.0).T + [0.5, 1.0, 0.0]
    assert np.abs(mb.root_pos_w[15:] - expect).max() < TOL
    assert np.abs(mb.root_pos_w[:15] - expect[0]).max() < TOL
    assert np.abs(quat.to_matrix(mb.root_rot_w[15:]) - _rz(90.0) @ quat.to_matrix(src.root_rot_w)).max() < TOL
    assert np.array_equal(mb.joint_rot_b[15:], src.joint_rot_b)
    rec = out.meta["composed"]
    assert rec[0]["frames"] == [0, 29] and rec[1]["frames"] == [15, 34] and rec[1]["shift_frames"] == 15
    assert rec[1]["characters"] == {"Performer": "Performer_2"}

    # a negative shift in frames is relative too: a then holds its first pose while b plays its first 4 frames
    out = compose_clips([a, b], [Placement(), Placement(shift_frames=-4)])
    assert out.frames == 34 and np.array_equal(out.characters[0].root_pos_w[:5],
                                               np.repeat(a.characters[0].root_pos_w[:1], 5, axis=0))
    assert np.array_equal(out.characters[1].root_pos_w[:20], src.root_pos_w)
    # overlap: only the frames both inputs cover
    out = compose_clips([a, b], pls, span="overlap")
    assert out.frames == 15 and np.array_equal(out.characters[0].root_pos_w, a.characters[0].root_pos_w[15:])
    assert np.abs(out.characters[1].root_pos_w - expect[:15]).max() < TOL
    with pytest.raises(InputError, match="do not overlap"):
        compose_clips([a, b], [Placement(), Placement(shift_s=2.0)], span="overlap")


def test_compose_moves_props_with_their_clip():
    rng = np.random.default_rng(123)
    ball = Prop("Ball", 0.11, 0.45, rng.uniform(-1, 1, (20, 3)), quat.normalize(rng.normal(size=(20, 4))))
    other = Prop("Ball", 0.11, 0.45, rng.uniform(-1, 1, (30, 3)), quat.normalize(rng.normal(size=(30, 4))))
    a = Clip(30.0, [_random_motion(rng, 30)], "a", props=[other])
    b = Clip(30.0, [_random_motion(rng, 20)], "b", props=[ball])
    out = compose_clips([a, b], [Placement(), Placement((0.5, 1.0, 0.0), -30.0, shift_frames=5)])
    assert [p.name for p in out.props] == ["Ball_1", "Ball_2"] and out.props[0].frames == out.frames == 30
    moved = out.props[1]
    expect = ball.pos_w @ _rz(-30.0).T + [0.5, 1.0, 0.0]
    assert np.abs(moved.pos_w[5:25] - expect).max() < TOL and np.abs(moved.pos_w[:5] - expect[0]).max() < TOL
    assert np.abs(moved.pos_w[25:] - expect[-1]).max() < TOL
    assert np.abs(quat.to_matrix(moved.rot_w[5:25]) - _rz(-30.0) @ quat.to_matrix(ball.rot_w)).max() < TOL
    assert np.array_equal(out.props[0].pos_w, other.pos_w)
    assert out.meta["composed"][1]["props"] == {"Ball": "Ball_2"}


def test_compose_resamples_to_first_fps_and_keeps_multi_character_inputs(duo, demo):
    fast = make_demo_clip(DemoConfig(fps=60.0))
    out = compose_clips([duo, fast], [Placement(), Placement((3.0, 0.0, 0.0))])
    assert out.fps == 30.0 and [m.name for m in out.characters] == [*NAMES, "Performer"]
    ref = resample(fast, 30.0).characters[0]
    assert np.abs(out.characters[2].root_pos_w[:ref.frames] - (ref.root_pos_w + [3.0, 0.0, 0.0])).max() < TOL
    assert out.meta["composed"][1]["fps"] == 60.0
    with pytest.raises(InputError, match="renames one character"):
        compose_clips([duo, demo], [Placement(name="X"), Placement()])


def test_unique_names():
    assert unique_names(["P", "P"]) == ["P_1", "P_2"]
    assert unique_names(["A", "B"]) == ["A", "B"]
    assert unique_names(["A", "A", "A_1"]) == ["A_2", "A_3", "A_1"]
    assert unique_names(["Alice", "P"], [True, False]) == ["Alice", "P"]
    assert unique_names(["P", "P"], [True, False]) == ["P", "P_1"]
    with pytest.raises(InputError, match="given twice"):
        unique_names(["X", "X"], [True, True])


def test_argument_parsing():
    assert parse_shift("0.5") == (0.5, None) and parse_shift("-12f") == (0.0, -12) and parse_shift("1s") == (1.0, None)
    pls = placements_from_args(2, ["0,0,0", "1.2,-1,0"], ["0", "180"], None, ["A", "B"])
    assert pls[1] == Placement((1.2, -1.0, 0.0), 180.0, 0.0, None, "B")
    for args, msg in (((2, ["1,2,3"], None, None, None), "given 1 times for 2 inputs"),
                      ((1, ["1,2"], None, None, None), "expected X,Y,Z"),
                      ((1, ["1,nan,0"], None, None, None), "expected X,Y,Z"),
                      ((1, None, ["left"], None, None), "--yaw"),
                      ((1, None, None, ["soon"], None), "--shift")):
        with pytest.raises(InputError, match=msg):
            placements_from_args(*args)


# ------------------------------------------------------------------------------------------------ duo demo


def test_duo_demo_penetrates_on_purpose(duo, duo_report):
    r, arts = duo_report, duo.meta["artifacts"]
    assert r.characters == list(NAMES) and r.summary.inter_penetration_max_m > 0.05
    t = int(np.argmax(r.inter_penetration_m))
    pair = r.pair_name(int(r.inter_worst_pair[t]))
    assert {pair[0], pair[2]} == set(NAMES)
    assert r.inter_penetration_m[0] == 0.0 and check_characters(duo, device="cpu") == 0.0  # apart at frame 0
    assert r.summary.self_penetration_max_m < 0.01 and r.summary.foot_skate_m_s < 0.05  # only the on-purpose ones
    # the push: A's right hand inside B's torso by about push_depth (the hand aims there every frame)
    f0, f1 = arts["arm_into_chest"]["frames"]
    hand_frames = [f for f in range(f0, f1 + 1) if r.pair_name(int(r.inter_worst_pair[f]))
                   == [NAMES[0], "right_hand", NAMES[1], "torso"]]
    assert hand_frames and abs(r.inter_penetration_m[hand_frames].max() - DuoConfig.push_depth_m) < 0.01
    # the crossing: the torsos overlap by 0.22 m - pass_gap at the closest approach
    f0, f1 = arts["torsos_overlap"]["frames"]
    assert r.inter_penetration_m[f0:f1 + 1].max() > 2 * 0.11 - DuoConfig.pass_gap_m - 0.01
    assert (r.inter_penetration_m[:min(arts["arm_into_chest"]["frames"][0], f0) - 2] == 0.0).all()
    clean = analyze(make_duo_clip(CleanDuoConfig()), "cpu")
    assert clean.summary.inter_penetration_max_m == 0.0


def test_analysis_json_of_two_characters(duo, duo_report, tmp_path, capsys):
    save_clip(duo, tmp_path / "duo.usda")
    assert main(["analyze", str(tmp_path / "duo.usda"), "--json", str(tmp_path / "duo.json"), "--device", "cpu"]) == 0
    assert "inter-penetration max" in capsys.readouterr().out
    data = json.loads((tmp_path / "duo.json").read_text())
    assert data["characters"] == list(NAMES) and data["frames"] == duo.frames
    pf = data["per_frame"]
    inter = np.array(pf["inter_penetration_m"])
    assert inter.shape == (duo.frames,) and abs(data["summary"]["inter_penetration_max_m"] - inter.max()) < 1e-6
    assert np.abs(inter - duo_report.inter_penetration_m).max() < 1e-5  # the file gives the in-memory analysis
    worst = pf["worst_pair"]["inter"][int(np.argmax(inter))]
    assert worst[0] != worst[2] and {worst[0], worst[2]} == set(NAMES)
    assert all(w is None for w, d in zip(pf["worst_pair"]["inter"], inter) if d == 0.0)
    for key in ("self_penetration_m", "lowest_point_m", "root_height_m", "foot_stance", "foot_speed_m_s"):
        assert set(pf[key]) == set(NAMES)
    assert set(pf["foot_stance"][NAMES[1]]) == {"right_foot", "left_foot"}


# ------------------------------------------------------------------------------------------------ import


def _check_imported(duo_clip: Clip, parts: list[Clip], placements: list[Placement]):
    """duo_clip holds each part resampled to the first part's fps and placed."""
    fps = parts[0].fps
    for motion, part, pl in zip(duo_clip.characters, parts, placements):
        ref = resample(part, fps).characters[0] if part.fps != fps else part.characters[0]
        n = ref.frames
        rz = _rz(pl.yaw_deg)
        assert np.abs(motion.root_pos_w[:n] - (ref.root_pos_w @ rz.T + pl.offset_m)).max() < TOL_USD
        assert np.abs(quat.to_matrix(motion.root_rot_w[:n]) - rz @ quat.to_matrix(ref.root_rot_w)).max() < TOL_USD
        assert np.abs(motion.joint_rot_b[:n] - ref.joint_rot_b).max() < TOL_USD
        if n < duo_clip.frames:  # held last pose
            assert np.abs(motion.root_pos_w[n:] - motion.root_pos_w[n - 1]).max() < TOL_USD


@needs_shared(DEEPMIMIC)
def test_import_two_deepmimic_clips(tmp_path, capsys):
    walk, kick = DEEPMIMIC / "humanoid3d_walk.txt", DEEPMIMIC / "humanoid3d_spinkick.txt"  # 30 and 60 fps
    out = tmp_path / "duo.usda"
    argv = ["import", str(walk), str(kick), "-o", str(out), "--offset", "0,0,0", "--offset", "2,0.5,0",
            "--yaw", "0", "--yaw", "180", "--name", "Walker", "--name", "Kicker"]
    assert main(argv) == 0
    assert "resampled from 60 to 30 fps" in capsys.readouterr().out
    clip = load_clip(out)
    assert clip.fps == 30.0 and [m.name for m in clip.characters] == ["Walker", "Kicker"]
    parts = [import_motion(walk), import_motion(kick)]
    _check_imported(clip, parts, [Placement(), Placement((2.0, 0.5, 0.0), 180.0)])
    assert clip.meta["composer"] == "warpclean import" and len(clip.meta["composed"]) == 2


def test_import_two_bvh_files(tmp_path, demo):
    # BVH of our own skeleton written by export_bvh: one at 30 fps, one (clean, 60 fps) at 60
    export_bvh(demo, tmp_path / "a.bvh")
    export_bvh(make_demo_clip(DemoConfig(fps=60.0, float_height=0.0)), tmp_path / "b.bvh")
    pls = [Placement(), Placement((0.0, 1.5, 0.0), -90.0, shift_frames=0)]
    clip = import_sources([tmp_path / "a.bvh", tmp_path / "b.bvh"], pls, device="cpu")
    assert clip.fps == 30.0 and [m.name for m in clip.characters] == ["Performer_1", "Performer_2"]
    _check_imported(clip, [import_motion(tmp_path / "a.bvh"), import_motion(tmp_path / "b.bvh")], pls)
    assert any("resampled from 60 to 30 fps" in n for n in clip.meta["notes"])
    one = import_sources([tmp_path / "a.bvh"], [Placement((1.0, 0.0, 0.0), name="Solo")])
    assert one.characters[0].name == "Solo" and one.meta["importer"] == "bvh"
    assert np.abs(one.characters[0].root_pos_w - import_motion(tmp_path / "a.bvh").characters[0].root_pos_w
                  - [1.0, 0.0, 0.0]).max() < TOL


# ------------------------------------------------------------------------------------------------ checks


def test_check_characters_refusals(demo, duo):
    on_top = compose_clips([demo, demo], [Placement(), Placement((0.1, 0.0, 0.0))])
    on_top.source = "a.usda + b.usda"
    with pytest.raises(InputError, match=r"^a.usda \+ b.usda: characters start inside each other at frame 0: "
                                         r".*--force\)$"):
        check_characters(on_top, device="cpu")
    assert check_characters(on_top, force=True, device="cpu") > 0.10
    # touching by less than 10 cm is accepted (arms down at 0.6 m apart: the hands meet)
    near = compose_clips([demo, demo], [Placement(), Placement((0.0, 0.6, 0.0))])
    assert 0.0 < check_characters(near, device="cpu") <= 0.10
    apart = compose_clips([demo, demo], [Placement(), Placement((0.0, 2.0, 0.0))])
    assert check_characters(apart, device="cpu") == 0.0
    for clip, force in ((duo, False), (duo, True)):  # --force does not lift the character limit
        with pytest.raises(InputError, match="2 characters .*more than --max-characters 1"):
            check_characters(clip, max_characters=1, force=force, device="cpu")
    assert check_characters(demo, max_characters=1) == 0.0


# ------------------------------------------------------------------------------------------------ commands


def test_cli_demo_duo_and_compose_round_trip(tmp_path, capsys, demo):
    duo_path, solo = tmp_path / "duo.usda", tmp_path / "solo.usda"
    assert main(["demo", "--duo", "-o", str(duo_path)]) == 0
    assert "torsos_overlap, arm_into_chest" in capsys.readouterr().out
    back = load_clip(duo_path)
    assert [m.name for m in back.characters] == list(NAMES) and back.meta["artifacts"]["arm_into_chest"]["frames"]
    save_clip(demo, solo)
    out = tmp_path / "trio.usda"
    argv = ["compose", str(duo_path), str(solo), "-o", str(out), "--offset", "0,0,0", "--offset=-1.5,2,0",
            "--yaw", "0", "--yaw", "-45", "--shift", "0", "--shift", "10f"]
    assert main(argv) == 0
    assert "3 characters (WalkerA, WalkerB, Performer)" in capsys.readouterr().out
    got = load_clip(out)
    expect = compose_clips([load_clip(duo_path), load_clip(solo)],
                           [Placement(), Placement((-1.5, 2.0, 0.0), -45.0, shift_frames=10)], name="trio")
    assert got.name == "trio" and got.frames == expect.frames == 130
    for g, e in zip(got.characters, expect.characters):
        assert g.name == e.name and np.abs(g.root_pos_w - e.root_pos_w).max() < TOL_USD
        assert np.abs(quat.to_matrix(g.root_rot_w) - quat.to_matrix(e.root_rot_w)).max() < TOL_USD
    assert [r["clip"] for r in got.meta["composed"]] == ["demo_duo_crossing", "demo_step_reach"]


def _bad(argv, capsys, out, expect):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0], err
    assert not out.exists() and not list(out.parent.glob(f".{out.stem}*"))


def test_cli_bad_input_exit_2_one_line_nothing_written(tmp_path, capsys, demo):
    solo = tmp_path / "solo.usda"
    save_clip(demo, solo)
    out = tmp_path / "out.usda"
    base = ["compose", str(solo), str(solo), "-o", str(out)]
    _bad(["compose", str(solo), str(tmp_path / "missing.usda"), "-o", str(out)], capsys, out, "file not found")
    _bad(base, capsys, out, "characters start inside each other at frame 0")  # two copies on one spot
    _bad(base + ["--offset", "1,0,0"], capsys, out, "--offset given 1 times for 2 inputs")
    _bad(base + ["--offset", "0,0,0", "--offset", "1;0;0"], capsys, out, "expected X,Y,Z")
    _bad(base + ["--offset", "0,0,0", "--offset", "0,3,0", "--max-characters", "1"], capsys, out,
         "more than --max-characters 1")
    _bad(base + ["--offset", "0,0,0", "--offset", "0,3,0", "--shift", "0", "--shift", "9", "--span", "overlap"],
         capsys, out, "do not overlap in time")
    _bad(base + ["--offset", "0,0,0", "--offset", "0,3,0", "--name", "A", "--name", "A"], capsys, out, "given twice")
    _bad(base + ["--offset", "0,0,0", "--offset", "0,3,0", "--name", "A", "--name", "9lives"], capsys, out,
         "not a usable USD prim name")
    bvh = tmp_path / "a.bvh"
    export_bvh(demo, bvh)
    _bad(["import", str(bvh), str(bvh), "-o", str(out)], capsys, out, "characters start inside each other")
    _bad(["import", str(bvh), str(bvh), "-o", str(out), "--yaw", "90"], capsys, out, "--yaw given 1 times")
    # --force accepts the overlap (and only then is the output written)
    assert main(base + ["--force"]) == 0 and len(load_clip(out).characters) == 2
    capsys.readouterr()
    before = out.read_bytes()
    _existing = ["compose", str(solo), str(solo), "-o", str(out), "--offset", "0,0,0", "--offset", "0,3,0"]
    assert main(_existing) == 2 and "--force" in capsys.readouterr().err and out.read_bytes() == before


def test_quat_yaw_is_the_heading_of_the_turned_x_axis():
    rng = np.random.default_rng(3)
    deg = rng.uniform(-179.0, 179.0, 16)
    turns = np.stack([yaw_quaternion(d) for d in deg])
    assert np.allclose(np.degrees(quat.yaw(turns)), deg, atol=1e-9)
    # a pitch about the turned frame's own Y does not change the heading while it stays under 90 deg
    pitch = quat.from_axis_angle(np.broadcast_to([0.0, 1.0, 0.0], (16, 3)), rng.uniform(-1.2, 1.2, 16))
    assert np.allclose(np.degrees(quat.yaw(quat.mul(turns, pitch))), deg, atol=1e-9)
