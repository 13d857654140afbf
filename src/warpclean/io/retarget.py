"""Retarget a BVH motion of any skeleton onto our humanoid (HUMANOID).

Steps, in order:
1. Map joints: each of our 15 bodies gets one source joint, from `--map` entries first, then name tables (CMU, CMU's
   ASF names, Mixamo-style rigs, Daz/MotionBuilder, UE-style "thigh_l", 3ds Max Biped "Bip01 L Thigh", DeepMotion
   "l_upleg_JNT", DAZ Genesis "lThighBend"); the torso, unless named in the map, is the
   lowest common ancestor of the head and both upper arms (CMU's Spine1, Mixamo's Spine2; the spine joint below it
   when that is a neck, as in Biped), whose rotation carries
   the whole spine. Every body except the hands is required; the hands need a wrist/hand joint for the forearm's
   direction. A child's joint must lie below its parent's joint in the source tree.
2. Axes: the source's up axis is the coordinate axis nearest to hips -> head in its zero pose (all channels zero,
   OFFSETs only), its left axis the one nearest to right hip -> left hip; forward = left x up. C maps source
   vectors onto ours (Z up, X forward, Y left).
   Rigs whose zero pose is no standing pose (`zero_pose_is_bone_aligned`: the knees above the hips, as iClone /
   Character Creator's CC_Base_* rigs put every bone along +Y of its joint and keep the bind orientations in the
   motion) take both axes from the motion instead (mean hips -> head, mean right hip -> left hip), which also
   stands up a file whose root turns the whole world (iClone's Z-up RL_BoneRoot), and their offsets O_b from the
   motion's first frames (`offsets_from_motion`) instead of step 3.
3. Rest-pose offsets: O_b takes our rest (T-pose) frame of body b onto the source joint's zero-pose frame, matching
   bone directions (parent -> mapped child). Pelvis and torso match two directions (up to the spine/neck, left
   across the hips/shoulders), limbs and head the one bone direction by the shortest rotation (keeping the source's
   twist about the bone), the feet only their heading (feet are flat in a zero pose; the ankle -> toe direction
   points down in most rigs and would tip our flat foot).
4. Hinges: the source's knee or elbow may bend about another axis of its parent than ours (knee: Y, elbow: Z),
   e.g. a different arm twist in its zero pose; the parent's O_b gets a twist about its own bone that turns the
   source's mean bend axis onto ours (`_hinge_twist`). CMU's elbows need 30° of it.
5. Per frame our body's world rotation is W_b = C G_src C⁻¹ O_b; local rotations follow parent by parent. A knee
   or elbow keeps the angle about its axis that puts its child bone closest to the source's (what a hinge cannot
   follow, e.g. forearm pronation, is dropped and reported); the next joint down is then solved against the
   achieved parent, so the feet keep their world orientation.
6. Root: our pelvis origin sits at the source's hip-joint centre, scaled by our leg length over the source's (hip
   -> knee -> ankle in the zero pose), so strides fit our legs; then one vertical offset puts the lowest foot point
   (foot box corners) of the first frame on the ground. Nothing else is changed.
Units are detected from the hip height of the first frame (hip centre above the lowest foot/toe point) and
reported; the scaling itself comes from the leg lengths, so it does not depend on them.
"""

# Over 400 lines: the bone-name tables of the rig families it maps (CMU, Mixamo, Character Creator) beside the
# one retarget solve that reads them.

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from .. import quat
from ..character import HUMANOID, REVOLUTE
from ..clip import CharacterMotion
from ..errors import InputError
from ..kinematics import body_transforms
from .bvh import BvhMotion

HIP_HEIGHT_M = 0.88  # our humanoid's hip-joint centre above its soles (0.4215 + 0.4099 + 0.05 m), for the unit guess
KNOWN_UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "ft": 0.3048}
UNIT_SNAP = 0.25  # a guess within 25 % of a known unit is taken to be that unit

# Name bases per body, most specific first; a side is "left"/"l" or "right"/"r" before or after the base.
_BASES = {
    "upper_arm": ("arm", "upperarm", "shldr", "humerus", "uparm"),
    "lower_arm": ("forearm", "lowerarm", "radius", "elbow"),
    "hand": ("wrist", "hand"),
    "thigh": ("upleg", "thigh", "femur", "upperleg", "hip"),
    "shin": ("leg", "shin", "tibia", "lowerleg", "knee", "calf"),
    "foot": ("foot", "ankle"),
}
_CENTRE = {"pelvis": ("hips", "hip", "pelvis", "root"), "head": ("head",)}
_SIDES = {"left": ("left", "l"), "right": ("right", "r")}


@dataclass
class RetargetInfo:
    """What the retarget did: unit guess, scale, mapping, grounding (metres unless said)."""

    units: float  # metres per source unit (given or guessed)
    units_given: bool
    hip_height_units: float  # source hip-joint centre above its lowest foot point, first frame
    scale: float  # metres of ours per source unit (our leg length / the source's)
    mapping: dict[str, str] = field(default_factory=dict)  # our body -> source joint
    ground_offset_m: float = 0.0
    hinge_loss_deg: dict[str, float] = field(default_factory=dict)  # mean bone-direction error a hinge left, deg
    upright_fraction: float = 1.0  # frames whose head is above the hips (hips -> head within 60° of up)
    error_cm: dict[str, float] = field(default_factory=dict)  # per mapped body: mean |ours - source| (`joint_error`)

    def messages(self) -> list[str]:
        how = "given" if self.units_given else "guessed"
        out = [f"units: {self.units:.3g} m per unit ({how}; hip height {self.hip_height_units:.1f} units"
               f" = {self.hip_height_units * self.units:.2f} m)",
               f"scale: {self.scale:.4g} m per unit (leg length ratio), ground offset {self.ground_offset_m:+.3f} m"]
        if self.error_cm:
            worst = max(self.error_cm, key=self.error_cm.get)
            mean = float(np.mean(list(self.error_cm.values())))
            out.append(f"retarget error: {mean:.1f} cm mean over the {len(self.error_cm)} mapped joints (the "
                       f"source's joint positions, scaled, against ours, relative to the hips; worst {worst} "
                       f"{self.error_cm[worst]:.1f} cm)")
        if self.upright_fraction < 0.5:
            out.append(f"warning: the head is above the hips in only {100 * self.upright_fraction:.0f}% of the frames "
                       "(up is taken from the zero pose): the motion's world axes may differ from the skeleton's "
                       "(a rotated root?), or the clip is floor work")
        return out

    def to_meta(self) -> dict:
        return {"units_m": self.units, "units_given": self.units_given, "hip_height_units": self.hip_height_units,
                "scale_m_per_unit": self.scale, "joint_map": dict(self.mapping),
                "ground_offset_m": self.ground_offset_m, "hinge_loss_deg": dict(self.hinge_loss_deg),
                "retarget_error_cm": dict(self.error_cm)}


# ------------------------------------------------------------------------------------------------ joint mapping


def _normalise(names: list[str]) -> list[str]:
    """Lower case, namespace ("mixamorig:") and punctuation removed, and a prefix or suffix (3+ characters) all
    joints share ("bip01", DeepMotion's "_JNT"), or all but the root (a "root"/"Reference" joint above the rig).

    A name that is only the prefix or suffix stays as it is: 3ds Max Biped rigs (Truebones, Max exports) have a
    root called "Bip01" above "Bip01 Pelvis", "Bip01 L Thigh", ...; requiring every name to be longer than the
    prefix left the prefix on and nothing mapped."""
    out = ["".join(ch for ch in n.rsplit(":", 1)[-1].lower() if ch.isalnum()) for n in names]
    if len(out) < 3:
        return out
    for side in ("prefix", "suffix"):
        flip = (lambda s: s[::-1]) if side == "suffix" else (lambda s: s)
        common = flip(os.path.commonprefix([flip(n) for n in out]))
        if len(common) < 3:
            common = flip(os.path.commonprefix([flip(n) for n in out[1:]]))
        if len(common) >= 3:
            k = len(common)
            out = [n if len(n) <= k or not (n.startswith(common) if side == "prefix" else n.endswith(common))
                   else (n[k:] if side == "prefix" else n[:-k]) for n in out]
    return out


# Words some rigs put after a joint's name, tried only when no name matches exactly: DAZ Genesis 3/8 has
# "lThighBend" -> "lThighTwist", "lShldrBend", "lForearmBend" (the Bend joint is the bone's pivot); "_jnt" etc. on
# rigs where not every joint carries it (so `_normalise` cannot strip it as a common suffix).
_QUALIFIERS = ("bend", "jnt", "joint", "bone")


def _find(norm: list[str], candidates: list[str]) -> int | None:
    for cand in candidates:
        if cand in norm:
            return norm.index(cand)
    for cand in candidates:
        for q in _QUALIFIERS:
            if cand + q in norm:
                return norm.index(cand + q)
    return None


def _lowest_common_ancestor(bvh: BvhMotion, joints: list[int]) -> int:
    def chain(j: int) -> list[int]:
        out = []
        while j >= 0:
            out.append(j)
            j = bvh.joints[j].parent
        return out[::-1]

    chains = [chain(j) for j in joints]
    lca = chains[0][0]
    for level in zip(*chains):
        if len(set(level)) != 1:
            break
        lca = level[0]
    return lca


def map_joints(bvh: BvhMotion, joint_map: dict[str, str] | None = None, map_source: str | None = None) -> dict[str, int]:
    """Our body name -> source joint index, for every body. InputError (naming the BVH, or the map file for a bad
    map entry) when a required joint cannot be found or the mapping does not follow the source's tree."""
    names = bvh.names
    norm = _normalise(names)
    out: dict[str, int] = {}
    for body, joint in (joint_map or {}).items():
        where = map_source or bvh.source
        if body not in HUMANOID.body_names:
            raise InputError(where, f"joint map: {body!r} is not one of our bodies ({', '.join(HUMANOID.body_names)})")
        if joint not in names:
            raise InputError(where, f"joint map: {joint!r} (for {body}) is not a joint of {bvh.source}")
        out[body] = names.index(joint)
    for body, bases in _CENTRE.items():
        if body not in out and (j := _find(norm, list(bases))) is not None:
            out[body] = j
    if "pelvis" not in out:
        out["pelvis"] = 0  # the BVH root is the hips in nearly every rig
    for side, tokens in _SIDES.items():
        for part, bases in _BASES.items():
            body = f"{side}_{part}"
            if body not in out:
                j = _find(norm, [f for b in bases for t in tokens for f in (t + b, b + t)])
                if j is not None:
                    out[body] = j
    arms_head = [b for b in ("head", "left_upper_arm", "right_upper_arm") if b in out]
    if "torso" not in out and len(arms_head) == 3:
        lca = _lowest_common_ancestor(bvh, [out[b] for b in arms_head])
        # 3ds Max Biped hangs the clavicles under the neck: the common ancestor is then "Neck", whose rotation is a
        # head nod, not the chest's. Take the spine joint below it.
        parent = bvh.joints[lca].parent
        if "neck" in norm[lca] and parent >= 0 and parent != out["pelvis"] and parent in bvh.descendants(out["pelvis"]):
            lca = parent
        if lca != out["pelvis"] and lca in bvh.descendants(out["pelvis"]):
            out["torso"] = lca
    missing = [b for b in HUMANOID.body_names if b not in out]
    if missing:
        raise InputError(bvh.source, f"cannot map joints onto the humanoid: nothing for {', '.join(missing)} "
                                     f"(joints in the file: {', '.join(names[:40])}"
                                     f"{', ...' if len(names) > 40 else ''}); pass --map FILE, a JSON object of "
                                     f"our body -> their joint, e.g. {{\"{missing[0]}\": \"<their joint>\"}} "
                                     f"(our bodies: {', '.join(HUMANOID.body_names)})")
    for body in HUMANOID.bodies[1:]:
        parent = HUMANOID.bodies[body.parent].name
        if out[body.name] not in bvh.descendants(out[parent]):
            raise InputError(map_source or bvh.source,
                             f"joint map: {names[out[body.name]]!r} ({body.name}) is not below "
                             f"{names[out[parent]]!r} ({parent}) in the BVH hierarchy")
    return out


# ------------------------------------------------------------------------------------------------ small maths


def _snap_axis(v: np.ndarray, exclude: np.ndarray | None = None) -> np.ndarray:
    """The signed coordinate axis nearest to v (optionally not along `exclude`)."""
    v = np.array(v, float)
    if exclude is not None:
        v[np.abs(exclude) > 0.5] = 0.0
    axis = np.zeros(3)
    k = int(np.argmax(np.abs(v)))
    axis[k] = math.copysign(1.0, v[k])
    return axis


def _between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest rotation taking direction u onto direction v (x y z w)."""
    u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
    w = np.cross(u, v)
    c = float(np.dot(u, v))
    if c < -1.0 + 1e-9:  # opposite: any perpendicular axis
        perp = np.cross(u, [1.0, 0, 0]) if abs(u[0]) < 0.9 else np.cross(u, [0, 1.0, 0])
        return quat.from_axis_angle(perp, math.pi)
    return quat.normalize(np.array([w[0], w[1], w[2], 1.0 + c]))


def _frame(primary: np.ndarray, secondary: np.ndarray, primary_axis: int, secondary_axis: int) -> np.ndarray:
    """Rotation matrix whose column `primary_axis` is along `primary` and column `secondary_axis` lies in the plane
    of primary and secondary (Gram-Schmidt)."""
    p = primary / np.linalg.norm(primary)
    s = secondary - np.dot(secondary, p) * p
    s = s / np.linalg.norm(s)
    m = np.zeros((3, 3))
    m[:, primary_axis], m[:, secondary_axis] = p, s
    third = 3 - primary_axis - secondary_axis
    # right-handed: e_third = e_(third+1) x e_(third+2)
    m[:, third] = np.cross(m[:, (third + 1) % 3], m[:, (third + 2) % 3])
    return m


def _hinge_twist(parent_w: np.ndarray, child_w: np.ndarray, child, bone: np.ndarray) -> np.ndarray:
    """A twist of the parent about its own bone that turns the source's mean bend axis onto our hinge axis.

    The source's elbow (or knee) may bend about another axis of the upper arm than our Z (its arm twist in the zero
    pose differs from ours); projecting onto our axis would then drop part of the bend. The bend axis of a frame is
    d x v, d the child bone's rest direction and v where the source turns it (both in the parent's frame); their
    mean over all frames, signed by the way the joint bends, is turned about the parent's bone (so that bone keeps
    its direction) onto our axis, signed the way our joint range bends. Identity when the source hardly bends.
    """
    axis = np.asarray(child.joint.axis, float)
    bends = -1.0 if abs(child.joint.lower[0]) > abs(child.joint.upper[0]) else 1.0  # left elbow: [-2.79, 0]
    target = bends * axis
    d = bone / np.linalg.norm(bone)
    v = quat.rotate(quat.mul(quat.conj(parent_w), child_w), np.broadcast_to(d, parent_w.shape[:-1] + (3,)))
    mean = np.cross(d, v).mean(axis=0)  # already perpendicular to d
    if np.linalg.norm(mean) < math.sin(math.radians(5.0)):
        return quat.identity()
    target_perp = target - np.dot(target, d) * d
    angle = math.atan2(np.dot(np.cross(target_perp, mean), d), np.dot(target_perp, mean))
    return quat.from_axis_angle(d, angle)


def hinge_angle(q: np.ndarray, axis: np.ndarray, bone: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The angle (rad) about `axis` that turns the child bone direction `bone` closest to where q turns it, and
    the angle (rad) left between the two directions (the part of q a hinge cannot follow)."""
    axis = np.asarray(axis, float)
    d = np.asarray(bone, float) / np.linalg.norm(bone)
    v = quat.rotate(q, np.broadcast_to(d, q.shape[:-1] + (3,)))
    v_perp = v - (v @ axis)[..., None] * axis
    d_perp = d - np.dot(d, axis) * axis
    angle = np.arctan2(np.cross(d_perp, v_perp) @ axis, v_perp @ d_perp)
    achieved = quat.rotate(quat.from_axis_angle(np.broadcast_to(axis, q.shape[:-1] + (3,)), angle),
                           np.broadcast_to(d, q.shape[:-1] + (3,)))
    left = np.arccos(np.clip(np.sum(achieved * v, axis=-1), -1.0, 1.0))
    return angle, left


# ------------------------------------------------------------------------------------------------ retarget


def guess_units(hip_height_units: float) -> float:
    """Metres per unit from the source's hip height, snapped to a common unit when close to one."""
    guess = HIP_HEIGHT_M / hip_height_units
    for value in KNOWN_UNITS.values():
        if abs(guess / value - 1.0) < UNIT_SNAP:
            return value
    return guess


def _tip(bvh: BvhMotion, j: int, rest: np.ndarray) -> np.ndarray | None:
    """Zero-pose position of the joint's first child, or of its End Site."""
    kids = bvh.children(j)
    if kids:
        return rest[kids[0]]
    if bvh.joints[j].end_site is not None:
        return rest[j] + bvh.joints[j].end_site
    return None


def _foot_points() -> list[tuple[int, np.ndarray]]:
    """(body, corners [8, 3] in the body frame) of our feet's collision boxes."""
    out = []
    for name in HUMANOID.foot_bodies:
        b = HUMANOID.body_index(name)
        for s in HUMANOID.bodies[b].shapes:
            out.append((b, s.corners()))
    return out


def lowest_foot_point(motion: CharacterMotion) -> np.ndarray:
    """Per frame, the height (m) of the lowest corner of our foot boxes, by forward kinematics on the CPU."""
    pos, rot = body_transforms(motion, "cpu")
    lows = [np.min(pos[:, b, None, 2] + quat.rotate(rot[:, b, None, :], pts[None])[..., 2], axis=1)
            for b, pts in _foot_points()]
    return np.min(lows, axis=0)


def joint_error(motion: CharacterMotion, src: dict[str, int], pos_w: np.ndarray, scale: float) -> dict[str, float]:
    """Per mapped body but the pelvis: the mean over frames (cm) of the distance between our body origin and the
    source's mapped joint, scaled onto our size, both relative to the hips (our pelvis origin, the source's hip
    centre). What the rig's other proportions and the hinges leave of the source's pose."""
    pos, _ = body_transforms(motion, "cpu")
    ours = pos.astype(np.float64) - pos[:, :1]
    hips = 0.5 * (pos_w[:, src["left_thigh"]] + pos_w[:, src["right_thigh"]])
    out = {}
    for body, j in src.items():
        if body == "pelvis":
            continue
        d = np.linalg.norm(ours[:, HUMANOID.body_index(body)] - scale * (pos_w[:, j] - hips), axis=-1)
        out[body] = round(float(d.mean()) * 100.0, 2)
    return out


def zero_pose_is_bone_aligned(rest: np.ndarray, src: dict[str, int]) -> bool:
    """True where the zero pose (all channels zero) is no standing pose: both knees above their hips along the
    spine. Rigs whose every joint frame has its bone along one axis (iClone / Character Creator: CC_Base_*) put
    every bone along +Y in the zero pose, legs up, and keep the bind orientations in the motion's rotations."""
    hips = 0.5 * (rest[src["left_thigh"]] + rest[src["right_thigh"]])
    spine = rest[src["torso"]] - hips
    spine = spine / np.linalg.norm(spine)
    return all(np.dot(rest[src[f"{s}_shin"]] - rest[src[f"{s}_thigh"]], spine) > 0 for s in ("left", "right"))


def _trunk_and_limb_frames(p: np.ndarray, src: dict[str, int]) -> dict[str, np.ndarray]:
    """Our pelvis, torso and limbs' world rotations read off source joint positions p [J, 3] (our axes): the pelvis
    and torso by two directions (up the spine / neck, left across the hips / shoulders), each limb by the shortest
    rotation onto its bone (its twist is the hinge twist's to set). The zero pose's positions give the rest offsets
    O_b (its rotations are all identity); a frame's give W_b at that frame."""
    ours = HUMANOID
    lt, rt = src["left_thigh"], src["right_thigh"]
    out = {"pelvis": quat.from_matrix(_frame(p[src["torso"]] - 0.5 * (p[lt] + p[rt]), p[lt] - p[rt], 2, 1)),
           "torso": quat.from_matrix(_frame(p[src["head"]] - p[src["torso"]],
                                            p[src["left_upper_arm"]] - p[src["right_upper_arm"]], 2, 1))}
    for side in ("left", "right"):
        for part, child in (("upper_arm", "lower_arm"), ("lower_arm", "hand"), ("thigh", "shin"), ("shin", "foot")):
            b, k = f"{side}_{part}", f"{side}_{child}"
            out[b] = _between(ours.offsets[ours.body_index(k)], p[src[k]] - p[src[b]])
    return out


def _heading(toe: np.ndarray | None) -> np.ndarray:
    """Our flat foot (+X forward) turned to the horizontal heading of an ankle -> toe direction (identity without
    one, or where it points straight down)."""
    flat = None if toe is None else np.array([toe[0], toe[1], 0.0])
    return quat.identity() if flat is None or np.linalg.norm(flat) < 1e-9 else _between(np.array([1.0, 0, 0]), flat)


def offsets_from_motion(bvh: BvhMotion, src: dict[str, int], pos_w: np.ndarray, rot_w: np.ndarray
                        ) -> dict[str, np.ndarray]:
    """Rest-pose offsets O_b (as `retarget` takes them) read off the motion instead of the zero pose, from world
    joint positions and rotations in our axes [T, J, ...]: at one frame t0 our body's world rotation W_b comes from
    the source's joint positions (`_trunk_and_limb_frames`, the head level with the torso, each foot by its heading
    at the frame it is lowest, i.e. flat on the ground), and O_b = G_b(t0)^-1 W_b(t0), so that G_b(t) O_b follows
    the source's rotations at every other frame."""
    world0 = _trunk_and_limb_frames(pos_w[0], src)
    world0["head"] = world0["torso"]
    offsets = {b: quat.mul(quat.conj(rot_w[0, src[b]]), w) for b, w in world0.items()}
    for side in ("left", "right"):
        foot = src[f"{side}_foot"]
        kids = bvh.children(foot)
        t0 = int(np.argmin(pos_w[:, foot, 2]))
        toe = None if not kids else pos_w[t0, kids[0]] - pos_w[t0, foot]
        offsets[f"{side}_foot"] = quat.mul(quat.conj(rot_w[t0, foot]), _heading(toe))
    return offsets


def _check_zero_pose(bvh: BvhMotion, src: dict[str, int], rest: np.ndarray) -> None:
    """InputError when two joints the rest-pose alignment takes a direction between coincide in the zero pose
    (zero OFFSETs): the directions would be 0/0, i.e. NaN rotations and numpy warnings instead of one clear line."""
    size = float(np.ptp(rest, axis=0).max()) if len(rest) > 1 else 0.0
    if size <= 0.0:
        raise InputError(bvh.source, "all joints are at the same point in the zero pose (all OFFSETs zero?)")
    pairs = [("left_thigh", "right_thigh"), ("left_upper_arm", "right_upper_arm"), ("torso", "head")]
    pairs += [(f"{s}_{a}", f"{s}_{b}") for s in ("left", "right")
              for a, b in (("upper_arm", "lower_arm"), ("lower_arm", "hand"), ("thigh", "shin"), ("shin", "foot"))]
    for a, b in pairs:
        if np.linalg.norm(rest[src[b]] - rest[src[a]]) <= 1e-6 * size:
            raise InputError(bvh.source, f"joints {bvh.names[src[a]]!r} ({a}) and {bvh.names[src[b]]!r} ({b}) are at "
                                         "the same point in the zero pose (OFFSET zero?): cannot retarget")
    hips = 0.5 * (rest[src["left_thigh"]] + rest[src["right_thigh"]])
    if np.linalg.norm(rest[src["torso"]] - hips) <= 1e-6 * size:
        raise InputError(bvh.source, f"the torso joint {bvh.names[src['torso']]!r} is at the hip centre in the zero "
                                     "pose: cannot find the spine's direction")


def retarget(bvh: BvhMotion, units: float | None = None, joint_map: dict[str, str] | None = None,
             map_source: str | None = None, name: str = "Performer") -> tuple[CharacterMotion, RetargetInfo]:
    """Retarget every frame of `bvh` onto HUMANOID (see the module docstring). Returns the motion and what was done."""
    src = map_joints(bvh, joint_map, map_source)
    ours = HUMANOID
    rest_src = bvh.rest_positions()
    lt, rt = src["left_thigh"], src["right_thigh"]
    _check_zero_pose(bvh, src, rest_src)

    pos_src, rot_src = bvh.world_transforms()
    bone_aligned = zero_pose_is_bone_aligned(rest_src, src)

    # axes: source vector -> ours, from the zero pose; from the motion itself where the zero pose is no standing pose
    if bone_aligned:
        hips_t = 0.5 * (pos_src[:, lt] + pos_src[:, rt])
        up = _snap_axis((pos_src[:, src["head"]] - hips_t).mean(axis=0))
        left = _snap_axis((pos_src[:, lt] - pos_src[:, rt]).mean(axis=0), exclude=up)
    else:
        hip_rest = 0.5 * (rest_src[lt] + rest_src[rt])
        up = _snap_axis(rest_src[src["head"]] - hip_rest)
        left = _snap_axis(rest_src[lt] - rest_src[rt], exclude=up)
    c_mat = np.stack([np.cross(left, up), left, up])  # rows: forward, left, up
    c_q = quat.from_matrix(c_mat)
    rest = rest_src @ c_mat.T

    def tip_dir(body: str) -> np.ndarray | None:
        t = _tip(bvh, src[body], rest_src)
        return None if t is None else c_mat @ (t - rest_src[src[body]])

    # per-frame source transforms in our axes
    pos_w = pos_src @ c_mat.T
    rot_w = quat.mul(quat.mul(c_q, rot_src), quat.conj(c_q))
    t = bvh.frames

    if bone_aligned:  # the zero pose's bone directions say nothing of a standing pose: read them off the motion
        offsets = offsets_from_motion(bvh, src, pos_w, rot_w)
    else:
        # rest-pose offsets O_b (our frame -> the source joint's zero-pose frame, both in our axes)
        offsets = _trunk_and_limb_frames(rest, src)
        head_dir = tip_dir("head")
        # (a head End Site or child at the head itself, e.g. a facial bone, gives no direction: keep the head
        # upright rather than a rotation made of rounding noise)
        neck = np.linalg.norm(rest[src["head"]] - rest[src["torso"]])
        offsets["head"] = (quat.identity() if head_dir is None or np.linalg.norm(head_dir) < 0.01 * neck
                           else _between(np.array([0, 0, 1.0]), head_dir))
        for side in ("left", "right"):
            offsets[f"{side}_foot"] = _heading(tip_dir(f"{side}_foot"))

    world = {b: quat.mul(rot_w[:, src[b]], offsets[b]) for b in offsets}
    for body in ours.bodies:
        if body.joint.kind == REVOLUTE:
            parent = ours.bodies[body.parent].name
            spin = _hinge_twist(world[parent], world[body.name], body, ours.offsets[ours.body_index(body.name)])
            offsets[parent] = quat.mul(offsets[parent], spin)
            world[parent] = quat.mul(world[parent], spin)
    actual = np.zeros((t, ours.body_count, 4))
    local = quat.identity((t, ours.body_count))
    actual[:, 0] = world["pelvis"]
    hinge_loss = {}
    for i, body in enumerate(ours.bodies[1:], start=1):
        parent_rot = actual[:, body.parent]
        if body.name not in world:  # the hands: a fixed wrist
            actual[:, i] = parent_rot
            continue
        q = quat.mul(quat.conj(parent_rot), world[body.name])
        if body.joint.kind == REVOLUTE:
            axis = np.asarray(body.joint.axis, float)
            child = next(k for k, c in enumerate(ours.bodies) if c.parent == i)
            angle, left = hinge_angle(q, axis, ours.offsets[child])
            hinge_loss[body.joint.name] = float(np.degrees(left).mean())
            q = quat.from_axis_angle(np.broadcast_to(axis, (t, 3)), angle)
        local[:, i] = q
        actual[:, i] = quat.mul(parent_rot, q)

    # root: the source's hip centre, scaled by the leg-length ratio
    def leg(side: str, r: np.ndarray) -> float:
        th, sh, ft = (src[f"{side}_{p}"] if r is rest else ours.body_index(f"{side}_{p}")
                      for p in ("thigh", "shin", "foot"))
        return float(np.linalg.norm(r[sh] - r[th]) + np.linalg.norm(r[ft] - r[sh]))

    ours_rest = ours.rest_positions
    src_leg = 0.5 * (leg("left", rest) + leg("right", rest))
    our_leg = 0.5 * (leg("left", ours_rest) + leg("right", ours_rest))
    if src_leg <= 1e-9:
        raise InputError(bvh.source, "the legs have zero length in the zero pose (all OFFSETs zero?)")
    scale = our_leg / src_leg
    hip_w = 0.5 * (pos_w[:, lt] + pos_w[:, rt])
    root_pos = scale * hip_w

    # unit guess: hip centre above the lowest foot joint / toe / end site of the first frame
    foot_joints = [j for s in ("left", "right") for j in [src[f"{s}_foot"], *bvh.descendants(src[f"{s}_foot"])]]
    heights = [pos_w[0, j, 2] for j in foot_joints]
    for j in foot_joints:
        if bvh.joints[j].end_site is not None:
            heights.append((pos_w[0, j] + quat.rotate(rot_w[0, j], c_mat @ bvh.joints[j].end_site))[2])
    hip_height = float(hip_w[0, 2] - min(heights))
    if hip_height <= 1e-9:
        raise InputError(bvh.source, "the hips are not above the feet in the first frame")
    units_given = units is not None
    units = float(units) if units_given else guess_units(hip_height)

    motion = CharacterMotion(name, root_pos, quat.continuous(actual[:, 0]), quat.continuous(local))
    ground = float(lowest_foot_point(CharacterMotion(name, root_pos[:1], motion.root_rot_w[:1],
                                                     motion.joint_rot_b[:1]))[0])
    motion.root_pos_w[:, 2] -= ground
    # A file whose every frame turns the root by a fixed tilt (world axes other than the skeleton's) imports lying
    # on its side with nothing said: the up axis comes from the zero pose. Not corrected (floor work looks the
    # same), but reported.
    spine = pos_w[:, src["head"]] - hip_w
    upright = float(np.mean(spine[:, 2] > 0.5 * np.linalg.norm(spine, axis=1)))
    info = RetargetInfo(units, units_given, hip_height, scale, {b: bvh.names[j] for b, j in src.items()},
                        -ground, hinge_loss, upright, joint_error(motion, src, pos_w, scale))
    return motion, info
