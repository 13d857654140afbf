"""Rigs and files found by the robustness sweep: 3ds Max Biped names (a root called "Bip01", clavicles under the
neck), DeepMotion's "_JNT" suffix, DAZ Genesis "...Bend" joints, zero-length bones, UTF-16 files, --units errors
naming the file, and a motion whose world is tilted from its skeleton's zero pose."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from test_bvh import SMALL
from test_retarget import _write, foreign_bvh, our_motion
from warpclean import quat
from warpclean.errors import InputError
from warpclean.io.bvh import BvhJoint, BvhMotion, parse_bvh, read_bvh
from warpclean.io.importers import import_motion
from warpclean.io.retarget import map_joints


def _rig(spec: list[tuple[str, str | None]]) -> BvhMotion:
    names = [n for n, _ in spec]
    joints = [BvhJoint(n, -1 if p is None else names.index(p), np.array([0.0, 1.0, 0.0])) for n, p in spec]
    return BvhMotion(joints, 1 / 30, np.zeros((1, 0)), "rig.bvh")


def _mapped(spec) -> dict[str, str]:
    bvh = _rig(spec)
    return {body: bvh.names[j] for body, j in map_joints(bvh).items()}


def test_biped_rig_with_a_bip01_root():
    b = "Bip01"
    spec = [(b, None), (f"{b} Pelvis", b), (f"{b} Spine", f"{b} Pelvis"), (f"{b} Spine1", f"{b} Spine"),
            (f"{b} Spine2", f"{b} Spine1"), (f"{b} Neck", f"{b} Spine2"), (f"{b} Head", f"{b} Neck")]
    for s in ("L", "R"):  # Biped: clavicles under the neck, thighs under the spine
        spec += [(f"{b} {s} Clavicle", f"{b} Neck"), (f"{b} {s} UpperArm", f"{b} {s} Clavicle"),
                 (f"{b} {s} Forearm", f"{b} {s} UpperArm"), (f"{b} {s} Hand", f"{b} {s} Forearm"),
                 (f"{b} {s} Thigh", f"{b} Spine"), (f"{b} {s} Calf", f"{b} {s} Thigh"),
                 (f"{b} {s} Foot", f"{b} {s} Calf"), (f"{b} {s} Toe0", f"{b} {s} Foot")]
    got = _mapped(spec)
    assert got["pelvis"] == "Bip01 Pelvis" and got["head"] == "Bip01 Head"
    assert got["torso"] == "Bip01 Spine2"  # not the neck the clavicles hang from
    assert got["left_thigh"] == "Bip01 L Thigh" and got["left_shin"] == "Bip01 L Calf"
    assert got["right_upper_arm"] == "Bip01 R UpperArm" and got["right_lower_arm"] == "Bip01 R Forearm"


def test_deepmotion_suffix_and_daz_bend_joints():
    spec = [("hips_JNT", None), ("spine_JNT", "hips_JNT"), ("spine1_JNT", "spine_JNT"), ("neck_JNT", "spine1_JNT"),
            ("head_JNT", "neck_JNT")]
    for s in ("l", "r"):
        spec += [(f"{s}_shoulder_JNT", "spine1_JNT"), (f"{s}_arm_JNT", f"{s}_shoulder_JNT"),
                 (f"{s}_forearm_JNT", f"{s}_arm_JNT"), (f"{s}_hand_JNT", f"{s}_forearm_JNT"),
                 (f"{s}_upleg_JNT", "hips_JNT"), (f"{s}_leg_JNT", f"{s}_upleg_JNT"), (f"{s}_foot_JNT", f"{s}_leg_JNT")]
    got = _mapped(spec)
    assert got["left_thigh"] == "l_upleg_JNT" and got["left_shin"] == "l_leg_JNT" and got["torso"] == "spine1_JNT"
    spec = [("hip", None), ("pelvis", "hip"), ("abdomenLower", "hip"), ("chestUpper", "abdomenLower"),
            ("neckLower", "chestUpper"), ("head", "neckLower")]
    for s in ("l", "r"):  # DAZ Genesis 8
        spec += [(f"{s}Collar", "chestUpper"), (f"{s}ShldrBend", f"{s}Collar"), (f"{s}ShldrTwist", f"{s}ShldrBend"),
                 (f"{s}ForearmBend", f"{s}ShldrTwist"), (f"{s}ForearmTwist", f"{s}ForearmBend"),
                 (f"{s}Hand", f"{s}ForearmTwist"), (f"{s}ThighBend", "pelvis"), (f"{s}ThighTwist", f"{s}ThighBend"),
                 (f"{s}Shin", f"{s}ThighTwist"), (f"{s}Foot", f"{s}Shin")]
    got = _mapped(spec)
    assert got["left_thigh"] == "lThighBend" and got["right_upper_arm"] == "rShldrBend"
    assert got["left_lower_arm"] == "lForearmBend" and got["torso"] == "chestUpper"


def test_zero_length_bone_is_one_clear_error(tmp_path):
    bvh = foreign_bvh(our_motion(5))
    foot = bvh.names.index("mixamorig:LeftFoot")
    bvh.joints[foot].offset = np.zeros(3)
    path = _write(tmp_path, bvh)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy 0/0 warnings on the way
        with pytest.raises(InputError) as err:
            import_motion(path)
    msg = str(err.value)
    assert msg.startswith(str(path)) and "mixamorig:LeftLeg" in msg and "same point" in msg


def test_utf16_bvh_reads_like_utf8(tmp_path):
    path = tmp_path / "u16.bvh"
    path.write_bytes(SMALL.encode("utf-16"))
    got, want = read_bvh(path), parse_bvh(SMALL)
    assert got.names == want.names and np.array_equal(got.values, want.values)


def test_units_error_names_the_file(tmp_path):
    path = _write(tmp_path, foreign_bvh(our_motion(3)))
    for bad in ("furlong", "0", "-1"):
        with pytest.raises(InputError) as err:
            import_motion(path, units=bad)
        assert str(err.value).startswith(str(path)) and "--units" in str(err.value)


def test_tilted_world_is_reported(tmp_path):
    bvh = foreign_bvh(our_motion(10))
    assert not any(n.startswith("warning") for n in import_motion(_write(tmp_path, bvh)).meta["notes"])
    # every frame turns the root 90° about the file's X: the file's world is no longer its zero pose's
    tilt = quat.from_axis_angle(np.array([1.0, 0, 0]), np.pi / 2)
    root = quat.from_euler(np.radians(bvh.values[:, 3:6]), "xyz")
    bvh.values[:, 3:6] = np.degrees(quat.to_euler_xyz(quat.mul(tilt, root)))
    bvh.values[:, 0:3] = quat.rotate(tilt, bvh.values[:, 0:3])
    notes = import_motion(_write(tmp_path, bvh, "tilted.bvh")).meta["notes"]
    assert any(n.startswith("warning: the head is above the hips in only") for n in notes)
