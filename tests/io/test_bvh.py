"""BVH parsing and writing, channel orders, our export -> import round trip, the commands, and bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.cli import main
from warpclean.clip import CharacterMotion, Clip
from warpclean.errors import InputError
from warpclean.io.bvh import BvhJoint, BvhMotion, format_bvh, parse_bvh, read_bvh
from warpclean.io.importers import clip_to_bvh, export_bvh, import_motion

SMALL = """HIERARCHY\r
ROOT Hips\r
{\r
\tOFFSET 0 0 0\r
\tCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\r
\tJOINT Chest\r
\t{\r
\t\tOFFSET 0.0 10.0 0.0\r
\t\tCHANNELS 3 Xrotation Zrotation Yrotation\r
\t\tEnd Site\r
\t\t{\r
\t\t\tOFFSET 0 5 0\r
\t\t}\r
\t}\r
\tJOINT Arm\r
\t{\r
\t\tOFFSET   3.0  8.0   0.0\r
\t\tCHANNELS 4 Xposition Zrotation Yposition Yrotation\r
\t\tEnd Site\r
\t\t{\r
\t\t\tOFFSET 4 0 0\r
\t\t}\r
\t}\r
}\r
MOTION\r
Frames: 2\r
Frame Time: 0.04\r
1 2 3 0 0 0 0 0 0 3 0 8 0\r
1 2 3 90 0 0 30 0 0 3 90 8 0\r
"""


def _rot(axis: str, deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def test_parse_small_file_crlf_and_any_channel_order():
    bvh = parse_bvh(SMALL, "small.bvh")
    assert bvh.names == ["Hips", "Chest", "Arm"] and bvh.frames == 2 and abs(bvh.fps - 25.0) < 1e-9
    assert bvh.joints[1].rotation_order == "xzy" and bvh.joints[2].rotation_order == "zy"
    np.testing.assert_allclose(bvh.joints[1].end_site, [0, 5, 0])
    pos, rot = bvh.world_transforms()
    # frame 1: root at (1, 2, 3) turned 90 deg about Y; the Arm's position channels replace its OFFSET (3, 8, 0)
    r_root = _rot("y", 90)
    np.testing.assert_allclose(pos[1, 0], [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(pos[1, 1], [1, 2, 3] + r_root @ [0, 10, 0], atol=1e-12)
    np.testing.assert_allclose(pos[1, 2], [1, 2, 3] + r_root @ [3, 8, 0], atol=1e-12)
    np.testing.assert_allclose(quat.to_matrix(rot[1, 1]), r_root @ _rot("x", 30), atol=1e-12)
    np.testing.assert_allclose(quat.to_matrix(rot[1, 2]), r_root @ _rot("z", 90), atol=1e-12)


@pytest.mark.parametrize("order", ["".join(p) for p in itertools.permutations("xyz")])
def test_rotation_orders_compose_in_listed_order(order):
    rng = np.random.default_rng(123)
    angles = rng.uniform(-170, 170, size=(5, 3))
    channels = " ".join(f"{a.upper()}rotation" for a in order)
    text = (f"HIERARCHY\nROOT R\n{{\n OFFSET 0 0 0\n CHANNELS 3 {channels}\n End Site\n {{\n OFFSET 0 1 0\n }}\n}}\n"
            f"MOTION\nFrames: 5\nFrame Time: 0.01\n" + "\n".join(" ".join(f"{v:.12f}" for v in row) for row in angles))
    rot = parse_bvh(text, "o.bvh").local_rotations()[:, 0]
    for f in range(5):
        ref = _rot(order[0], angles[f, 0]) @ _rot(order[1], angles[f, 1]) @ _rot(order[2], angles[f, 2])
        np.testing.assert_allclose(quat.to_matrix(rot[f]), ref, atol=1e-9)


def test_format_then_parse_is_the_same_motion():
    rng = np.random.default_rng(123)
    # listed breadth first (a, b, d, c): the file is depth first (a, b, c, d), its columns must follow
    joints = [BvhJoint("a", -1, np.zeros(3), ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                                              "Yrotation"]),
              BvhJoint("b", 0, np.array([0.0, 1.5, 0.0]), ["Yrotation", "Xrotation", "Zrotation"]),
              BvhJoint("d", 0, np.array([-1.0, 0.0, 0.0]), ["Xrotation", "Zrotation"]),
              BvhJoint("c", 1, np.array([0.5, 0.0, 0.25]), ["Zrotation", "Yrotation", "Xrotation"], np.ones(3))]
    values = rng.uniform(-90, 90, size=(7, 14))
    motion = BvhMotion(joints, 1 / 60, values)
    back = parse_bvh(format_bvh(motion), "x.bvh")
    assert back.names == ["a", "b", "c", "d"]
    perm = [0, 1, 3, 2]
    assert [j.channels for j in back.joints] == [joints[i].channels for i in perm]
    np.testing.assert_allclose(back.joints[2].end_site, np.ones(3))
    np.testing.assert_allclose(back.world_transforms()[0], motion.world_transforms()[0][:, perm], atol=1e-5)
    np.testing.assert_allclose(back.local_rotations(), motion.local_rotations()[:, perm], atol=1e-7)


def random_clip(frames=40, seed=123, height=2.0) -> Clip:
    """A random clip on our humanoid, its root well above the ground (so any grounding would show)."""
    rng = np.random.default_rng(seed)
    rot = quat.normalize(rng.normal(size=(frames, HUMANOID.body_count, 4)))
    rot[:, 0] = quat.identity((frames,))
    root = rng.normal(size=(frames, 3)) + [5.0, -3.0, height]
    m = CharacterMotion("Performer", root, quat.normalize(rng.normal(size=(frames, 4))), rot)
    return Clip(30.0, [m], "random", None).validate()


def _rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(quat.angle(quat.mul(quat.conj(a), b)).max())


def test_export_then_import_gives_the_clip_back(tmp_path):
    clip = random_clip()
    out = export_bvh(clip, tmp_path / "out.bvh")
    text = out.read_text()
    assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" in text
    back = import_motion(out)
    a, b = clip.characters[0], back.characters[0]
    assert back.fps == 30.0 and back.frames == clip.frames and back.meta["own_skeleton"]
    assert np.abs(a.root_pos_w - b.root_pos_w).max() < 1e-5  # no scaling, no grounding
    assert _rotation_error(a.root_rot_w, b.root_rot_w) < 1e-4
    assert _rotation_error(a.joint_rot_b[:, 1:], b.joint_rot_b[:, 1:]) < 1e-4


def test_export_is_y_up_facing_z_and_metres():
    clip = random_clip(frames=2)
    m = clip.characters[0]
    m.root_pos_w[:] = [1.0, 2.0, 0.9]  # forward 1, left 2, up 0.9
    m.root_rot_w[:] = quat.identity((2,))
    m.joint_rot_b[:] = quat.identity((2, HUMANOID.body_count))
    bvh = clip_to_bvh(clip)
    np.testing.assert_allclose(bvh.values[0, :3], [2.0, 0.9, 1.0])  # BVH X = our Y (left), Y = up, Z = forward
    np.testing.assert_allclose(bvh.values[:, 3:], 0.0, atol=1e-9)  # T-pose: every channel zero
    pos, _ = bvh.world_transforms()
    np.testing.assert_allclose(pos[0, bvh.names.index("head"), 1] - pos[0, 0, 1], 0.236151 + 0.223894, atol=1e-9)
    assert pos[0, bvh.names.index("left_hand"), 0] - pos[0, 0, 0] > 0.7  # left arm along +X


def test_channels_are_our_joint_dofs():
    """Zrotation, Xrotation, Yrotation carry our X, Y, Z angles (the DOF our joint limits use)."""
    clip = random_clip(frames=1)
    m = clip.characters[0]
    knee = HUMANOID.body_index("left_shin")
    m.joint_rot_b[0, knee] = quat.from_axis_angle([0, 1.0, 0], 0.7)  # our knee: about Y
    bvh = clip_to_bvh(clip)
    col = bvh.channel_columns()[knee]
    np.testing.assert_allclose(bvh.values[0, col], [0.0, np.degrees(0.7), 0.0], atol=1e-9)


def test_export_refuses_existing_output_and_several_characters(tmp_path):
    clip = random_clip(frames=3)
    out = tmp_path / "o.bvh"
    out.write_text("keep")
    with pytest.raises(InputError, match="output exists"):
        export_bvh(clip, out)
    assert out.read_text() == "keep"
    two = Clip(30.0, [clip.characters[0], clip.characters[0].copy()], "two")
    two.characters[1].name = "B"
    with pytest.raises(InputError, match="2 characters"):
        export_bvh(two, tmp_path / "two.bvh")
    assert not (tmp_path / "two.bvh").exists()
    export_bvh(two, tmp_path / "two.bvh", character="B")
    assert import_motion(tmp_path / "two.bvh").frames == 3


def test_commands_export_then_import(tmp_path, capsys):
    from warpclean.io.usd_clip import load_clip, save_clip

    clip = random_clip(frames=12)
    save_clip(clip, tmp_path / "in.usda")
    assert main(["export", str(tmp_path / "in.usda"), "-o", str(tmp_path / "o.bvh")]) == 0
    assert main(["import", str(tmp_path / "o.bvh"), "-o", str(tmp_path / "back.usda")]) == 0
    assert "own skeleton" in capsys.readouterr().out
    back = load_clip(tmp_path / "back.usda")
    assert np.abs(back.characters[0].root_pos_w - clip.characters[0].root_pos_w).max() < 1e-5
    assert _rotation_error(back.characters[0].joint_rot_b[:, 1:], clip.characters[0].joint_rot_b[:, 1:]) < 1e-4
    # an existing output is refused with exit code 2 and left as it was
    before = (tmp_path / "back.usda").read_bytes()
    assert main(["import", str(tmp_path / "o.bvh"), "-o", str(tmp_path / "back.usda")]) == 2
    assert (tmp_path / "back.usda").read_bytes() == before


# ------------------------------------------------------------------------------------------------ bad input


def _small_lines() -> list[str]:
    return SMALL.replace("\r", "").splitlines()


def _variant(**edits) -> str:
    lines = _small_lines()
    for index, value in edits.items():
        lines[int(index[1:])] = value
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("text, problem", [
    ("\n".join(_small_lines()[:-1]) + "\n", "ends after 1 of 2 frames"),  # truncated motion
    ("\n".join(_small_lines()[:12]) + "\n", "file ends early"),  # truncated hierarchy
    (_variant(l28="1 2 3 90 0 0 30 0 0 3 90 8"), "line 29: frame 1 has 12 values"),
    (_variant(l28="1 2 3 90 0 0 30 0 abc 3 90 8 0"), "line 29: 'abc' is not a number"),
    (_variant(l28="1 2 3 90 0 0 nan 0 0 3 90 8 0"), "line 29: non-finite"),
    (_variant(l8="\t\tCHANNELS 3 Xrotation Zrotation"), "line 9: CHANNELS says 3 but lists 2"),
    (_variant(l8="\t\tCHANNELS 3 Xrotation Zrotation Wrotation"), "unknown channel 'Wrotation'"),
    (_variant(l7="\t\tOFFSET 0.0 ten 0.0"), "line 8: 'ten' is not a number"),
    (_variant(l25="Frames: 0"), "zero frames"),
    (_variant(l26="Frame Time: 0"), "Frame Time 0 must be positive"),
    (_variant(l0="HIERARCH"), "not a BVH file"),
    (_variant(l24="MOTON"), "expected MOTION"),
])
def test_malformed_bvh(tmp_path, text, problem):
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_bvh(path)
    msg = str(err.value)
    assert msg.startswith(str(path)) and problem in msg and "\n" not in msg


def test_absurd_frame_time_and_missing_file(tmp_path):
    path = tmp_path / "slow.bvh"
    path.write_text(_variant(l26="Frame Time: 10"))
    with pytest.raises(InputError, match="outside") as err:
        import_motion(path)
    assert str(path) in str(err.value)
    with pytest.raises(InputError, match="file not found") as err:
        import_motion(tmp_path / "missing.bvh")
    assert "missing.bvh" in str(err.value)


def test_cli_bad_input_is_one_line_exit_2_and_no_output(tmp_path, capsys):
    path = tmp_path / "bad.bvh"
    path.write_text("\n".join(_small_lines()[:-1]) + "\n")
    out = tmp_path / "o.usda"
    assert main(["import", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err
    assert not out.exists() and not list(tmp_path.glob(".o*"))
