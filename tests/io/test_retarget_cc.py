"""iClone / Character Creator rigs (`CC_Base_*`): every joint frame has its bone along +Y, so the zero pose stands
every bone up (legs too) and the bind orientations ride in the motion's rotations; the head's only child sits at
the head (a facial bone), twist bones carry nothing. Built here from our own motion, Y up under `CC_Base_Hip` and Z
up under an extra `RL_BoneRoot`, and imported back onto the motion they were made from (and the shared takes)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SHARED, needs_shared
from test_retarget import _write, our_motion
from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.io.bvh import BvhJoint, BvhMotion
from warpclean.io.importers import import_motion
from warpclean.io.retarget import map_joints, zero_pose_is_bone_aligned
from warpclean.kinematics import body_transforms

NAMES = HUMANOID.body_names
CC_TAKES = SHARED / "data" / "motions" / "cmu-cc"
# our axes (X forward, Y left, Z up) -> the file's (X left, Y up, Z forward)
P = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
P_Q = quat.from_matrix(P)
Z = np.array([0.0, 0.0, 1.0])


def flat_footed(motion):
    """`motion` with both feet level under the root's heading and the head's frame-0 turn taken out (a standing
    foot and a look ahead at frame 0: what a rig whose zero pose says nothing of them is read by)."""
    out = motion.copy()
    _, w = body_transforms(out, "cpu")
    w = w.astype(np.float64)
    yaw = out.root_rot_w
    for foot in ("left_foot", "right_foot"):
        f = NAMES.index(foot)
        out.joint_rot_b[:, f] = quat.mul(quat.conj(w[:, HUMANOID.bodies[f].parent]), yaw)
    h = NAMES.index("head")
    out.joint_rot_b[:, h] = quat.mul(quat.conj(out.joint_rot_b[:1, h]), out.joint_rot_b[:, h])
    return out


def cc_bvh(motion, z_up_root: bool = False, seed: int = 0) -> BvhMotion:
    """The motion on a CC rig: bones along +Y of their joints (a random twist about each bone), spine joints
    between pelvis and chest, neck twist, clavicles, an upper-arm twist bone, toes, a facial bone at the head;
    centimetres, ZXY channels. G_j = W_body B_j (B_j: +Y onto the joint's bone in our T-pose)."""
    rng = np.random.default_rng(seed)
    pos, w = body_transforms(motion, "cpu")
    pos, w = pos.astype(np.float64), w.astype(np.float64)
    rest = HUMANOID.rest_positions
    t = motion.frames

    def at(body, local):  # a point fixed in one of our bodies: (rest position, positions over time)
        b = NAMES.index(body)
        return rest[b] + np.asarray(local, float), pos[:, b] + quat.rotate(w[:, b], np.asarray(local, float))

    spec = [("CC_Base_Hip", None, "pelvis", at("pelvis", [0, 0, 0])),
            ("CC_Base_Pelvis", "CC_Base_Hip", "pelvis", at("pelvis", [0, 0, 0]))]
    for side, s, cap in (("left", 1.0, "L"), ("right", -1.0, "R")):
        spec += [(f"CC_Base_{cap}_Thigh", "CC_Base_Pelvis", f"{side}_thigh", at(f"{side}_thigh", [0, 0, 0])),
                 (f"CC_Base_{cap}_Calf", f"CC_Base_{cap}_Thigh", f"{side}_shin", at(f"{side}_shin", [0, 0, 0])),
                 (f"CC_Base_{cap}_Foot", f"CC_Base_{cap}_Calf", f"{side}_foot", at(f"{side}_foot", [0, 0, 0])),
                 (f"CC_Base_{cap}_ToeBase", f"CC_Base_{cap}_Foot", f"{side}_foot",
                  at(f"{side}_foot", [0.13, 0, -0.04]))]
    spec += [("CC_Base_Waist", "CC_Base_Hip", "pelvis", at("pelvis", [0, 0, 0.08])),
             ("CC_Base_Spine01", "CC_Base_Waist", "pelvis", at("pelvis", [0, 0, 0.16])),
             ("CC_Base_Spine02", "CC_Base_Spine01", "torso", at("torso", [0, 0, 0])),
             ("CC_Base_NeckTwist01", "CC_Base_Spine02", "torso", at("torso", [0, 0, 0.2])),
             ("CC_Base_Head", "CC_Base_NeckTwist01", "head", at("head", [0, 0, 0])),
             ("CC_Base_FacialBone", "CC_Base_Head", "head", at("head", [0, 0, 0]))]
    for side, s, cap in (("left", 1.0, "L"), ("right", -1.0, "R")):
        shoulder = HUMANOID.offsets[NAMES.index(f"{side}_upper_arm")]
        spec += [(f"CC_Base_{cap}_Clavicle", "CC_Base_Spine02", "torso", at("torso", shoulder - [0, s * 0.1, 0])),
                 (f"CC_Base_{cap}_Upperarm", f"CC_Base_{cap}_Clavicle", f"{side}_upper_arm",
                  at(f"{side}_upper_arm", [0, 0, 0])),
                 (f"CC_Base_{cap}_UpperarmTwist01", f"CC_Base_{cap}_Upperarm", f"{side}_upper_arm",
                  at(f"{side}_upper_arm", [0, 0, 0])),
                 (f"CC_Base_{cap}_Forearm", f"CC_Base_{cap}_Upperarm", f"{side}_lower_arm",
                  at(f"{side}_lower_arm", [0, 0, 0])),
                 (f"CC_Base_{cap}_Hand", f"CC_Base_{cap}_Forearm", f"{side}_hand", at(f"{side}_hand", [0, 0, 0]))]
    names = [n for n, *_ in spec]
    parent = [None if p is None else names.index(p) for _, p, *_ in spec]
    # each joint's bone: towards its first child that is not at the joint (a leaf: along its body's main axis)
    bind = []
    for j, (name, _, body, (r, _)) in enumerate(spec):
        kids = [k for k in range(len(spec)) if parent[k] == j and np.linalg.norm(spec[k][3][0] - r) > 1e-9]
        bone = spec[kids[0]][3][0] - r if kids else (Z if body in ("head", "pelvis") else rest[NAMES.index(body)]
                                                     - rest[HUMANOID.bodies[NAMES.index(body)].parent])
        v = bone / np.linalg.norm(bone)
        if np.dot(v, Z) < -1.0 + 1e-9:  # straight down (the legs): half a turn about the forward axis
            b = quat.from_axis_angle([1.0, 0, 0], np.pi)
        else:  # the shortest rotation from +Z onto the bone
            b = quat.normalize(np.array([*np.cross(Z, v), 1.0 + np.dot(Z, v)]))
        bind.append(quat.mul(quat.from_axis_angle(bone / np.linalg.norm(bone), rng.uniform(-np.pi, np.pi)), b))
    g = [quat.mul(w[:, NAMES.index(body)], bind[j]) for j, (_, _, body, _) in enumerate(spec)]
    joints, values = [], []
    order = "zxy"
    channels = ["Zrotation", "Xrotation", "Yrotation"]
    to_file = lambda q: quat.mul(quat.mul(P_Q, q), quat.conj(P_Q))  # noqa: E731
    if z_up_root:  # the file's Y-up world turned Z up by a root above the hip: +Y -> +Z about the file's X
        turn = quat.from_axis_angle([1.0, 0, 0], np.pi / 2)
        joints.append(BvhJoint("RL_BoneRoot", -1, np.zeros(3), ["Xposition", "Yposition", "Zposition", *channels]))
        values += [np.zeros((t, 3)), np.tile(np.degrees(quat.to_euler(turn, order)), (t, 1))]
    base = len(joints)
    for j, (name, _, _, (r, p_t)) in enumerate(spec):
        p = parent[j]
        if p is None:
            offset = np.zeros(3)
            joints.append(BvhJoint(name, base - 1, offset, ["Xposition", "Yposition", "Zposition", *channels]))
            values.append(p_t @ P.T * 100.0)
            local = g[j]
        else:
            offset = quat.rotate(quat.conj(bind[p]), r - spec[p][3][0])
            tip = None
            if not any(parent[k] == j for k in range(len(spec))):
                tip = P @ quat.rotate(quat.conj(bind[j]), 0.05 * Z) * 100.0
            joints.append(BvhJoint(name, base + p, P @ offset * 100.0, list(channels), tip))
            local = quat.mul(quat.conj(g[p]), g[j])
        values.append(np.degrees(quat.to_euler(to_file(local), order)))
    return BvhMotion(joints, 1 / 30, np.concatenate(values, axis=1), "cc.bvh")


@pytest.mark.parametrize("z_up_root", [False, True], ids=["y_up_hip_root", "z_up_rl_boneroot"])
def test_cc_rig_retargets_onto_the_motion_it_was_made_from(tmp_path, z_up_root):
    motion = flat_footed(our_motion())
    bvh = cc_bvh(motion, z_up_root)
    src = map_joints(bvh)
    assert bvh.names[src["torso"]] == "CC_Base_Spine02" and bvh.names[src["head"]] == "CC_Base_Head"
    assert zero_pose_is_bone_aligned(bvh.rest_positions(), src)
    clip = import_motion(_write(tmp_path, bvh, "cc.bvh"))
    got = clip.characters[0]
    pos_a, _ = body_transforms(motion, "cpu")
    pos_b, _ = body_transforms(got, "cpu")
    # every body where the motion has it (relative to the root), the root's path, and every joint's rotation
    err = np.linalg.norm((pos_b - pos_b[:, :1]) - (pos_a - pos_a[:, :1]), axis=-1)
    assert err.max() < 2e-3, NAMES[int(np.argmax(err.max(axis=0)))]
    np.testing.assert_allclose(got.root_pos_w[:, :2], motion.root_pos_w[:, :2], atol=1e-4)
    moved = np.ptp(got.root_pos_w[:, 0])
    assert moved > 1.0  # the root walks (the motion goes 2.4 m): not in place
    angle = quat.angle(quat.mul(quat.conj(motion.joint_rot_b[:, 1:]), got.joint_rot_b[:, 1:]))
    hands = [NAMES.index("left_hand") - 1, NAMES.index("right_hand") - 1]  # our wrists are fixed
    assert np.delete(angle, hands, axis=1).max() < np.radians(0.5)
    assert quat.angle(quat.mul(quat.conj(motion.root_rot_w), got.root_rot_w)).max() < np.radians(0.5)


@needs_shared(CC_TAKES / "005_01.bvh")
@pytest.mark.parametrize("take", ["005_01", "006_02"])  # a walk and a dribbling walk
def test_shared_cc_walks_import_standing_and_walking(take):
    from warpclean.analysis.artifacts import analyze

    clip = import_motion(CC_TAKES / f"{take}.bvh")
    s = analyze(clip, "cpu").summary
    root = clip.characters[0].root_pos_w
    assert np.ptp(root[:, :2], axis=0).max() > 2.0  # 4-5 m walked
    assert 0.75 < root[:, 2].min() and root[:, 2].max() < 1.0  # standing height all through
    assert s.self_penetration_frames < 0.1 * clip.frames  # the head was in the upper arm on 80-100 % of frames
    assert s.ground_penetration_mm < 2.0 and s.floating_mm < 30.0


def test_every_import_says_its_retarget_error(tmp_path):
    motion = flat_footed(our_motion())
    clip = import_motion(_write(tmp_path, cc_bvh(motion), "cc.bvh"))
    err = clip.meta["retarget_error_cm"]
    assert set(err) == set(NAMES) - {"pelvis"}
    assert max(err.values()) < 0.5  # this rig's joints sit where ours do: nothing is left but rounding
    assert any(n.startswith("retarget error: ") and "14 mapped joints" in n for n in clip.meta["notes"])
    assert not any(n.startswith("warning:") for n in clip.meta["notes"])


def test_a_body_inside_another_on_most_frames_is_warned_of(tmp_path):
    motion = flat_footed(our_motion())
    for side, s in (("left", 1.0), ("right", -1.0)):  # both arms swung 100 degrees in, through the chest
        b = NAMES.index(f"{side}_upper_arm")
        inward = quat.from_axis_angle(np.tile([0.0, 0.0, 1.0], (motion.frames, 1)),
                                      np.full(motion.frames, -s * np.radians(100.0)))
        motion.joint_rot_b[:, b] = inward
    clip = import_motion(_write(tmp_path, cc_bvh(motion), "cc.bvh"))
    warnings = [n for n in clip.meta["notes"] if n.startswith("warning: a body is more than 1 cm inside another")]
    assert len(warnings) == 1 and "the rig may be mapped wrong" in warnings[0]
