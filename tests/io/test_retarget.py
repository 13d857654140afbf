"""Retargeting foreign BVH skeletons onto our humanoid: name tables, --map, rest-pose alignment, scale, grounding,
units, the real CMU take, and skeletons that cannot be mapped."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import CMU_BVH, needs_shared
from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.clip import CharacterMotion
from warpclean.errors import InputError
from warpclean.io.bvh import BvhJoint, BvhMotion, format_bvh
from warpclean.io.importers import import_motion
from warpclean.io.retarget import lowest_foot_point, map_joints
from warpclean.kinematics import body_transforms

NAMES = HUMANOID.body_names
X = np.array([1.0, 0, 0])
# the foreign file's axes: Y up, left along -X, facing -Z (v_src = Q v_ours), units cm
Q = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
Q_Q = quat.from_matrix(Q)
CM = 100.0


def our_motion(frames: int = 60) -> CharacterMotion:
    """A smooth motion on our humanoid: every joint swinging within its range, root walking and turning."""
    rng = np.random.default_rng(123)
    t = np.arange(frames)[:, None] / 30.0
    rot = quat.identity((frames, HUMANOID.body_count))
    for i, body in enumerate(HUMANOID.bodies[1:], start=1):
        kind = body.joint.kind
        if kind == "spherical":
            amp, phase, freq = rng.uniform(0.1, 0.4, 3), rng.uniform(0, 6.3, 3), rng.uniform(0.5, 1.5, 3)
            rot[:, i] = quat.from_euler(amp * np.sin(2 * np.pi * freq * t + phase), "xyz")
        elif kind == "revolute":
            lo, hi = body.joint.lower[0], body.joint.upper[0]
            bend = 0.15 + 0.5 * (1 + np.sin(2 * np.pi * t[:, 0] + rng.uniform(0, 6.3)))  # 0.15 .. 1.15 rad
            rot[:, i] = quat.from_axis_angle(np.broadcast_to(body.joint.axis, (frames, 3)),
                                             bend if hi > abs(lo) else -bend)
    root = np.stack([1.2 * t[:, 0], 0.1 * np.sin(t[:, 0]), 0.86 + 0.02 * np.sin(6 * t[:, 0])], axis=1)
    yaw = quat.from_axis_angle(np.broadcast_to([0, 0, 1.0], (frames, 3)), 0.3 * t[:, 0])
    return CharacterMotion("Performer", root, yaw, rot)


def _rest_offsets() -> dict[str, np.ndarray]:
    """O_b of the foreign rig: its zero pose is an A-pose (arms 45° down) with the legs splayed 5°."""
    o = {b: quat.identity() for b in NAMES}
    for side, s in (("left", 1.0), ("right", -1.0)):
        for part in ("upper_arm", "lower_arm", "hand"):
            o[f"{side}_{part}"] = quat.from_axis_angle(X, -s * np.pi / 4)
        for part in ("thigh", "shin"):
            o[f"{side}_{part}"] = quat.from_axis_angle(X, s * np.radians(5.0))
    return o


def foreign_bvh(motion: CharacterMotion, names: dict[str, str] | None = None, prefix: str = "mixamorig:") -> BvhMotion:
    """The motion on a Mixamo-style rig: Hips 5 cm above the hip joints, a 3-joint spine sharing the torso
    rotation, Neck + Head, clavicles, toes, A-pose arms, splayed legs, other axes, centimetres, XYZ channels.
    Built from the motion's own body rotations, independently of the retargeter: S_b = W_b O_b⁻¹."""
    names = names or {}
    t = motion.frames
    _, w = body_transforms(motion, "cpu")
    w = w.astype(np.float64)
    o = _rest_offsets()
    off = HUMANOID.offsets
    world = {b: quat.mul(w[:, i], quat.conj(o[b])) for i, b in enumerate(NAMES)}
    half = quat.slerp(quat.identity((t,)), motion.joint_rot_b[:, NAMES.index("torso")], 0.5)
    spine = quat.mul(world["pelvis"], half)
    # (name, parent, offset in our axes and metres, world rotation in our axes)
    spec = [("Hips", None, np.zeros(3), world["pelvis"]),
            ("Spine", "Hips", [0, 0, 0.10], spine),
            ("Spine1", "Spine", [0, 0, 0.136151], world["torso"]),
            ("Spine2", "Spine1", [0, 0, 0.0], world["torso"]),
            ("Neck", "Spine2", off[NAMES.index("head")], world["torso"]),
            ("Head", "Neck", [0, 0, 0.1], world["head"])]
    for side, s, cap in (("left", 1.0, "Left"), ("right", -1.0, "Right")):
        arm = off[NAMES.index(f"{side}_upper_arm")] - [0, s * 0.1, 0]
        spec += [(f"{cap}Shoulder", "Spine2", arm, world["torso"]),
                 (f"{cap}Arm", f"{cap}Shoulder", [0, s * 0.1, 0], world[f"{side}_upper_arm"]),
                 (f"{cap}ForeArm", f"{cap}Arm", quat.rotate(o[f"{side}_upper_arm"], off[NAMES.index(f"{side}_lower_arm")]),
                  world[f"{side}_lower_arm"]),
                 (f"{cap}Hand", f"{cap}ForeArm", quat.rotate(o[f"{side}_lower_arm"], off[NAMES.index(f"{side}_hand")]),
                  quat.normalize(np.random.default_rng(1).normal(size=(t, 4)))),  # our wrist is fixed: ignored
                 (f"{cap}UpLeg", "Hips", off[NAMES.index(f"{side}_thigh")], world[f"{side}_thigh"]),
                 (f"{cap}Leg", f"{cap}UpLeg", quat.rotate(o[f"{side}_thigh"], off[NAMES.index(f"{side}_shin")]),
                  world[f"{side}_shin"]),
                 (f"{cap}Foot", f"{cap}Leg", quat.rotate(o[f"{side}_shin"], off[NAMES.index(f"{side}_foot")]),
                  world[f"{side}_foot"]),
                 (f"{cap}ToeBase", f"{cap}Foot", [0.13, 0, -0.04], world[f"{side}_foot"])]  # toe below the ankle
    index = {}
    joints, world_rots = [], []
    for name, parent, offset, rot in spec:
        p = -1 if parent is None else index[parent]
        index[name] = len(joints)
        # offsets are given as if Hips sat at our pelvis origin; it sits 5 cm higher
        offset = np.asarray(offset, float) - ([0, 0, 0.05] if parent == "Hips" else 0.0)
        channels = ["Xrotation", "Yrotation", "Zrotation"]
        if p < 0:
            channels = ["Xposition", "Yposition", "Zposition", *channels]
        tip = Q @ [0, 0, 15.0] if name == "Head" else (Q @ [5.0, 0, 0] if "Toe" in name else None)
        joints.append(BvhJoint(prefix + names.get(name, name), p, Q @ offset * CM, channels, tip))
        world_rots.append(rot)
    values = []
    hips_pos = motion.root_pos_w + quat.rotate(world["pelvis"], [0, 0, 0.05])  # Hips sit 5 cm above the hip joints
    for j, joint in enumerate(joints):
        parent_rot = world_rots[joint.parent] if joint.parent >= 0 else quat.identity((t,))
        local = quat.mul(quat.conj(parent_rot), world_rots[j])
        local_src = quat.mul(quat.mul(Q_Q, local), quat.conj(Q_Q))
        if joint.parent < 0:
            values.append(hips_pos @ Q.T * CM)
        values.append(np.degrees(quat.to_euler_xyz(local_src)))
    return BvhMotion(joints, 1 / 30, np.concatenate(values, axis=1), "foreign.bvh")


def _write(tmp_path, bvh: BvhMotion, name="foreign.bvh"):
    path = tmp_path / name
    path.write_text(format_bvh(bvh, decimals=8))
    return path


def test_mixamo_rig_retargets_onto_the_motion_it_was_made_from(tmp_path):
    motion = our_motion()
    clip = import_motion(_write(tmp_path, foreign_bvh(motion)))
    got = clip.characters[0]
    meta = clip.meta
    assert clip.fps == 30.0 and clip.frames == motion.frames and not meta["own_skeleton"]
    assert meta["joint_map"]["torso"] == "mixamorig:Spine2" and meta["joint_map"]["left_shin"] == "mixamorig:LeftLeg"
    assert meta["units_m"] == 0.01 and not meta["units_given"]  # guessed: centimetres
    assert abs(meta["scale_m_per_unit"] - 0.01) < 1e-9  # same leg length in cm
    assert any("units: 0.01 m per unit" in n for n in meta["notes"])
    # body positions relative to the root, and every joint rotation, are the original motion's
    pos_a, _ = body_transforms(motion, "cpu")
    pos_b, _ = body_transforms(got, "cpu")
    np.testing.assert_allclose(pos_b - pos_b[:, :1], pos_a - pos_a[:, :1], atol=1e-5)
    err = quat.angle(quat.mul(quat.conj(motion.joint_rot_b[:, 1:]), got.joint_rot_b[:, 1:]))
    assert err.max() < 1e-5, NAMES[1 + int(np.argmax(err.max(axis=0)))]
    assert quat.angle(quat.mul(quat.conj(motion.root_rot_w), got.root_rot_w)).max() < 1e-5
    # root: same horizontal path; one vertical offset that puts the first frame's lowest foot point on the ground
    np.testing.assert_allclose(got.root_pos_w[:, :2], motion.root_pos_w[:, :2], atol=1e-6)
    dz = got.root_pos_w[:, 2] - motion.root_pos_w[:, 2]
    np.testing.assert_allclose(dz, dz[0], atol=1e-6)
    np.testing.assert_allclose(dz[0], -lowest_foot_point(motion)[0], atol=1e-5)
    assert abs(lowest_foot_point(got)[0]) < 1e-5


def test_scale_follows_leg_length_and_units_override(tmp_path):
    motion = our_motion(20)
    bvh = foreign_bvh(motion)
    for j in bvh.joints:  # a rig 20 % larger (still centimetres)
        j.offset = j.offset * 1.2
    bvh.values[:, :3] *= 1.2
    clip = import_motion(_write(tmp_path, bvh), units="inch")
    assert clip.meta["units_m"] == 0.0254 and clip.meta["units_given"]
    assert abs(clip.meta["scale_m_per_unit"] - 0.01 / 1.2) < 1e-9
    # strides scale with the legs: the horizontal path is the original's
    np.testing.assert_allclose(clip.characters[0].root_pos_w[:, :2], motion.root_pos_w[:, :2], atol=1e-6)


def test_trim_start_end(tmp_path):
    clip = import_motion(_write(tmp_path, foreign_bvh(our_motion(30))), start=5, end=25)
    assert clip.frames == 20 and clip.meta["trim"] == [5, 25]
    assert abs(lowest_foot_point(clip.characters[0])[0]) < 1e-5  # grounded at the first kept frame


def _skeleton(spec: list[tuple[str, str | None]]) -> BvhMotion:
    names = [n for n, _ in spec]
    joints = [BvhJoint(n, -1 if p is None else names.index(p), np.array([0.0, 1.0, 0.0])) for n, p in spec]
    return BvhMotion(joints, 1 / 30, np.zeros((1, 0)), "rig.bvh")


def _limbs(fmt: dict[str, str], root: str, spine_top: str) -> list[tuple[str, str | None]]:
    out = []
    for s in ("l", "r"):
        f = {k: v.format(s=s, S={"l": "Left", "r": "Right"}[s]) for k, v in fmt.items()}
        out += [(f["clav"], spine_top), (f["ua"], f["clav"]), (f["la"], f["ua"]), (f["hand"], f["la"]),
                (f["th"], root), (f["sh"], f["th"]), (f["ft"], f["sh"])]
    return out


@pytest.mark.parametrize("rig, expect", [
    ("cmu", {"pelvis": "Hips", "torso": "Spine1", "head": "Head", "left_upper_arm": "LeftArm",
             "left_lower_arm": "LeftForeArm", "left_hand": "LeftHand", "right_thigh": "RightUpLeg",
             "right_shin": "RightLeg", "right_foot": "RightFoot"}),
    ("asf", {"pelvis": "root", "torso": "thorax", "head": "head", "left_upper_arm": "lhumerus",
             "left_lower_arm": "lradius", "left_hand": "lwrist", "right_thigh": "rfemur", "right_shin": "rtibia",
             "right_foot": "rfoot"}),
    ("daz", {"pelvis": "hip", "torso": "chest", "head": "head", "left_upper_arm": "lShldr",
             "left_lower_arm": "lForeArm", "left_hand": "lHand", "right_thigh": "rThigh", "right_shin": "rShin",
             "right_foot": "rFoot"}),
    ("ue", {"pelvis": "pelvis", "torso": "spine_03", "head": "head", "left_upper_arm": "upperarm_l",
            "left_lower_arm": "lowerarm_l", "left_hand": "hand_l", "right_thigh": "thigh_r", "right_shin": "calf_r",
            "right_foot": "foot_r"}),
])
def test_name_tables(rig, expect):
    if rig == "cmu":  # as in CMU's BVH conversion (01_01.bvh)
        spec = [("Hips", None), ("LowerBack", "Hips"), ("Spine", "LowerBack"), ("Spine1", "Spine"),
                ("Neck", "Spine1"), ("Neck1", "Neck"), ("Head", "Neck1")]
        spec += _limbs({"clav": "{S}Shoulder", "ua": "{S}Arm", "la": "{S}ForeArm", "hand": "{S}Hand",
                        "th": "{S}UpLeg", "sh": "{S}Leg", "ft": "{S}Foot"}, "Hips", "Spine1")
        spec.insert(1, ("LHipJoint", "Hips"))
    elif rig == "asf":  # CMU's ASF bone names
        spec = [("root", None), ("lowerback", "root"), ("upperback", "lowerback"), ("thorax", "upperback"),
                ("lowerneck", "thorax"), ("upperneck", "lowerneck"), ("head", "upperneck")]
        spec += _limbs({"clav": "{s}clavicle", "ua": "{s}humerus", "la": "{s}radius", "hand": "{s}wrist",
                        "th": "{s}femur", "sh": "{s}tibia", "ft": "{s}foot"}, "root", "thorax")
        spec += [("lhand", "lwrist"), ("rhand", "rwrist")]
    elif rig == "daz":
        spec = [("hip", None), ("abdomen", "hip"), ("chest", "abdomen"), ("neck", "chest"), ("head", "neck")]
        spec += _limbs({"clav": "{s}Collar", "ua": "{s}Shldr", "la": "{s}ForeArm", "hand": "{s}Hand",
                        "th": "{s}Thigh", "sh": "{s}Shin", "ft": "{s}Foot"}, "hip", "chest")
    else:
        spec = [("root", None), ("pelvis", "root"), ("spine_01", "pelvis"), ("spine_02", "spine_01"),
                ("spine_03", "spine_02"), ("neck_01", "spine_03"), ("head", "neck_01")]
        spec += _limbs({"clav": "clavicle_{s}", "ua": "upperarm_{s}", "la": "lowerarm_{s}", "hand": "hand_{s}",
                        "th": "thigh_{s}", "sh": "calf_{s}", "ft": "foot_{s}"}, "pelvis", "spine_03")
    bvh = _skeleton(spec)
    got = {body: bvh.names[j] for body, j in map_joints(bvh).items()}
    assert set(got) == set(NAMES)
    for body, joint in expect.items():
        assert got[body] == joint, (body, got[body])


def test_unmappable_skeleton_names_the_file(tmp_path):
    names = {"Hips": "j0", "LeftArm": "j1", "RightArm": "j2", "LeftUpLeg": "j3", "RightUpLeg": "j4",
             "LeftLeg": "j5", "RightLeg": "j6", "Head": "j7"}
    path = _write(tmp_path, foreign_bvh(our_motion(10), names, prefix=""), "odd.bvh")
    with pytest.raises(InputError) as err:
        import_motion(path)
    msg = str(err.value)
    assert msg.startswith(str(path)) and "cannot map joints" in msg and "left_thigh" in msg and "--map" in msg
    # the same file with a --map file for the joints the tables miss
    mapping = {"left_upper_arm": "j1", "right_upper_arm": "j2", "left_thigh": "j3", "right_thigh": "j4",
               "left_shin": "j5", "right_shin": "j6", "head": "j7"}
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps(mapping))
    clip = import_motion(path, joint_map=map_file)
    assert clip.meta["joint_map"]["left_thigh"] == "j3" and clip.meta["joint_map"]["pelvis"] == "j0"
    motion = our_motion(10)
    err = quat.angle(quat.mul(quat.conj(motion.joint_rot_b[:, 1:]), clip.characters[0].joint_rot_b[:, 1:]))
    assert err.max() < 1e-5


def test_bad_joint_maps_name_the_map_file(tmp_path):
    path = _write(tmp_path, foreign_bvh(our_motion(5)))
    cases = [({"left_tail": "mixamorig:Hips"}, "not one of our bodies"),
             ({"left_shin": "NoSuchJoint"}, "is not a joint"),
             ({"left_shin": "mixamorig:RightLeg"}, "is not below")]
    for mapping, problem in cases:
        map_file = tmp_path / "m.json"
        map_file.write_text(json.dumps(mapping))
        with pytest.raises(InputError) as err:
            import_motion(path, joint_map=map_file)
        assert str(err.value).startswith(str(map_file)) and problem in str(err.value)
    map_file.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        import_motion(path, joint_map=map_file)
    with pytest.raises(InputError, match="--units"):
        import_motion(path, units="furlongs")


@needs_shared(CMU_BVH)
def test_cmu_take():
    clip = import_motion(CMU_BVH, start=1)
    m = clip.characters[0]
    assert clip.fps == 120.0 and clip.frames == 2751
    assert clip.meta["joint_map"]["torso"] == "Spine1"
    # units guessed near CMU's 0.0564 m per unit, and printed
    assert abs(clip.meta["units_m"] / 0.0564 - 1.0) < 0.1
    assert clip.meta["notes"][0].startswith("units: ")
    # standing at the start: plausible pelvis height
    assert 0.8 <= np.median(m.root_pos_w[:120, 2]) <= 1.1
    assert 0.5 <= m.root_pos_w[:, 2].min() and m.root_pos_w[:, 2].max() <= 1.6
    low = lowest_foot_point(m)
    assert abs(low[0]) < 1e-5  # grounded at the first kept frame
    assert abs(np.median(low)) < 0.05  # and the feet stay near the ground over the whole take
    assert np.percentile(low, 5) > -0.05
    # the knees and elbows are true hinges after the twist alignment: almost nothing left off
    assert max(clip.meta["hinge_loss_deg"].values()) < 1.0
    # the T-pose frame the converter added is frame 0; --start 0 keeps it
    assert import_motion(CMU_BVH, end=10).frames == 10
