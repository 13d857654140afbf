"""UsdSkel animation of any skeleton (Blender, Maya, Houdini, mocap vendors' .usd/.usda/.usdc/.usdz) as a BvhMotion.

`read_usd_skel` turns one Skeleton and its bound SkelAnimation into the same BvhMotion a BVH of that rig would parse
to, so the BVH `retarget` (name tables, --map, units, trimming) does the rest. This module knows nothing about our
humanoid beyond recognising one of our own clips (then it returns None and the importer loads the clip as it is).

Reading:
- The skeleton: the one named by `skeleton`, else the first Skeleton (stage order) bound to a SkelAnimation
  (`skel:animationSource` on it or inherited from a SkelRoot). Joints are its `joints` paths ("Hips/Spine/...");
  a joint's name is its last path component (the full path where that is not unique), its parent from the path.
- Rest pose: `bindTransforms` (skeleton space) made local, else `restTransforms` (local). The bind pose is the
  DCC's rest; restTransforms need not be (Blender 5.0 writes its first exported frame's pose there).
- The animation's `joints` may be in another order than the skeleton's and a subset of them: joints it lacks, and
  components (translations/rotations/scales) it does not author, keep their rest values. Values are read at every
  integer time code from startTimeCode to endTimeCode (the sampled span when the stage authors none), so sparse keys
  are interpolated the way USD does; timeCodesPerSecond is the fps.
- The skeleton prim's own world transform (rigid, optionally with a uniform scale, possibly animated) is applied on
  top of the root joints, so everything is in stage axes and stage units. metersPerUnit is returned for the
  importer to use as the units (only when authored: USD's fallback, centimetres, is often wrong in practice).
- Scales move children (a joint's world position comes from full affine composition), but rotations compose as
  rotations: a bone's direction is what the retarget uses, and a non-uniform scale has no rotation of its own.

The zero pose of the result is the skeleton's REST pose: BVH's zero pose has identity local rotations, while rigs
carry rest rotations (joint orients, Blender's Y-along-the-bone). With Wr_j the rest world rotations, every joint's
frame is turned back to world axes: offsets are the rest joint positions relative to the parent in world axes, world
rotations are W'_j = W_j Wr_j⁻¹ and local rotations L'_j = W'_parent⁻¹ W'_j (= Wr_parent L_j Wr_j⁻¹ without
scales), so L' = identity everywhere is exactly the rest pose. Channels: roots position + rotation; other joints
rotation, plus position channels where their animated translation is not their rest offset (rigs whose hip motion
sits below a static "Root" joint). Rotation channels are XYZ Euler angles in degrees (BVH semantics, see bvh.py).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from .. import quat
from ..character import HUMANOID
from ..errors import InputError
from .bvh import BvhJoint, BvhMotion
from .usd_clip import _frame_times, _skeleton_placement, open_stage, stage_fps

_ROT_CHANNELS = ["Xrotation", "Yrotation", "Zrotation"]
_POS_CHANNELS = ["Xposition", "Yposition", "Zposition"]
POSITION_TOLERANCE = 1e-5  # x skeleton size: an animated translation this close to the rest offset is the offset


@dataclass
class UsdSkelMotion:
    """A UsdSkel animation read as a BvhMotion (in stage axes and units), and where it came from."""

    motion: BvhMotion
    fps: float
    meters_per_unit: float | None  # the stage's metersPerUnit, None when not authored
    up_axis: str
    skeleton: str  # prim paths
    animation: str
    time_codes: tuple[float, float]

    def to_meta(self) -> dict:
        return {"usd_skeleton": self.skeleton, "usd_animation": self.animation, "usd_up_axis": self.up_axis,
                "usd_meters_per_unit": self.meters_per_unit, "usd_time_codes": list(self.time_codes)}


def _find_skeleton(stage: Usd.Stage, path: Path, skeleton: str | None) -> tuple[UsdSkel.Skeleton, UsdSkel.Animation]:
    def bound(prim: Usd.Prim) -> Usd.Prim | None:
        src = UsdSkel.BindingAPI(prim).GetInheritedAnimationSource()
        return src if src and src.IsA(UsdSkel.Animation) else None

    if skeleton is not None:
        prim = stage.GetPrimAtPath(skeleton) if skeleton.startswith("/") else Usd.Prim()
        if not prim or not prim.IsA(UsdSkel.Skeleton):
            raise InputError(path, f"--skeleton {skeleton!r}: no Skeleton prim at that path")
        anim = bound(prim)
        if anim is None:
            raise InputError(path, f"no animation: skeleton {skeleton} is not bound to a SkelAnimation "
                                   "(skel:animationSource)")
        return UsdSkel.Skeleton(prim), UsdSkel.Animation(anim)
    skeletons = [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    if not skeletons:
        raise InputError(path, "no UsdSkel Skeleton in the file")
    for prim in skeletons:
        anim = bound(prim)
        if anim is not None:
            return UsdSkel.Skeleton(prim), UsdSkel.Animation(anim)
    raise InputError(path, f"no animation: no Skeleton is bound to a SkelAnimation (skel:animationSource; "
                           f"skeletons: {', '.join(str(p.GetPath()) for p in skeletons[:4])})")


def _decompose(path: Path, mats: np.ndarray, names: list[str], what: str):
    """Local translations [J,3], rotations [J,4] and scales [J,3] of row-vector (Gf) matrices [J,4,4]."""
    lin = np.swapaxes(mats[:, :3, :3], 1, 2)  # column-vector linear parts: L = R diag(s)
    scale = np.linalg.norm(lin, axis=1)
    bad = ~np.isfinite(mats).all(axis=(1, 2)) | (scale < 1e-12).any(axis=1) | (np.linalg.det(lin) <= 0)
    if bad.any():
        j = int(np.argmax(bad))
        raise InputError(path, f"{what} of joint {names[j]!r} is not finite, degenerate or mirrored")
    return mats[:, 3, :3].copy(), quat.from_matrix(lin / scale[:, None, :]), scale


def _rest_locals(path: Path, skel: UsdSkel.Skeleton, names: list[str], parents: np.ndarray):
    # bindTransforms first: they are the DCC's rest pose (Blender's edit bones, Maya's bind pose). Blender 5.0's
    # exporter writes the pose of the first exported frame as restTransforms, and taking that for the zero pose
    # turned a clip whose first frame faces 46° off an axis by 90° (the retarget reads up/left off the zero pose).
    n = len(names)
    bind = skel.GetBindTransformsAttr().Get()
    if bind is None or len(bind) != n:
        rest = skel.GetRestTransformsAttr().Get()
        if rest is not None and len(rest) == n:
            return _decompose(path, np.asarray(rest, np.float64).reshape(n, 4, 4), names, "rest transform")
        raise InputError(path, f"skeleton {skel.GetPath()} has neither restTransforms nor bindTransforms for its "
                               f"{n} joints")
    world = np.asarray(bind, np.float64).reshape(n, 4, 4)
    local = world.copy()
    for j, p in enumerate(parents):
        if p >= 0:  # row vectors: world_j = local_j world_p
            local[j] = world[j] @ np.linalg.inv(world[p])
    return _decompose(path, local, names, "bind transform")


def _samples(path: Path, attr: Usd.Attribute, times: np.ndarray, n: int, width: int, where: str) -> np.ndarray | None:
    """Values [T, n, width] at every time code (USD interpolates between keys); None when nothing is authored."""
    if not attr or not attr.HasAuthoredValue():
        return None
    out = np.empty((len(times), n, width))
    for i, t in enumerate(times):
        value = attr.Get(Usd.TimeCode(t))
        arr = np.asarray(value, np.float64) if value is not None else np.zeros((0, width))
        if arr.shape != (n, width):
            raise InputError(path, f"{where}: {attr.GetName()} at time code {t:g} have shape {arr.shape}, "
                                   f"expected ({n}, {width})")
        if not np.isfinite(arr).all():
            raise InputError(path, f"{where}: non-finite {attr.GetName()} at time code {t:g}")
        out[i] = arr
    return out


def _names(joints: list[str]) -> list[str]:
    last = [j.rsplit("/", 1)[-1] for j in joints]
    return [n if last.count(n) == 1 else full for n, full in zip(last, joints)]


def read_usd_skel(src: str | os.PathLike, skeleton: str | None = None) -> UsdSkelMotion | None:
    """The animated skeleton of `src` as a BvhMotion whose zero pose is its rest pose (see the module docstring);
    None when that skeleton is warpclean's own (the file is one of our clips: load it with `load_clip`).
    InputError naming the file for an unreadable file, no skeleton or animation, zero frames, bad samples."""
    path = Path(src)
    stage = open_stage(path)
    skel, anim = _find_skeleton(stage, path, skeleton)
    joints = [str(j) for j in (skel.GetJointsAttr().Get() or [])]
    if joints == HUMANOID.joint_paths:
        return None
    if not joints:
        raise InputError(path, f"skeleton {skel.GetPath()} has no joints")
    topology = UsdSkel.Topology(joints)
    ok, why = topology.Validate()
    if not ok:
        raise InputError(path, f"skeleton {skel.GetPath()}: {why}")
    parents = np.array(topology.GetParentIndices(), np.int64)
    names = _names(joints)

    fps = stage_fps(stage, path)
    where = f"animation {anim.GetPath()}"
    attrs = (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr())
    if not any(a and a.GetNumTimeSamples() for a in attrs):
        raise InputError(path, f"{where} has no time samples (a pose, not a motion)")
    times = _frame_times(stage, [anim], path)

    # per frame local (translation, rotation, scale) of every joint: rest, overridden where the animation says
    rest_t, rest_q, rest_s = _rest_locals(path, skel, names, parents)
    anim_joints = [str(j) for j in (anim.GetJointsAttr().Get() or [])]
    index = {j: i for i, j in enumerate(joints)}
    cols = [(a, index[j]) for a, j in enumerate(anim_joints) if j in index]  # joints the skeleton lacks: ignored
    if not cols:
        raise InputError(path, f"{where} animates none of the joints of skeleton {skel.GetPath()}")
    a_idx, s_idx = np.array([a for a, _ in cols]), np.array([s for _, s in cols])
    t_count, n = len(times), len(joints)
    local = []
    for attr, rest_v, width in zip(attrs, (rest_t, rest_q, rest_s), (3, 4, 3)):
        values = np.broadcast_to(rest_v, (t_count, n, width)).copy()
        got = _samples(path, attr, times, len(anim_joints), width, where)
        if got is not None:
            values[:, s_idx] = got[:, a_idx]
        local.append(values)
    loc_t, loc_q, loc_s = local
    norm = np.linalg.norm(loc_q, axis=-1)
    if (norm < 1e-6).any():
        t_bad = times[np.argmax((norm < 1e-6).any(axis=1))]
        raise InputError(path, f"{where}: zero rotation quaternion at time code {t_bad:g}")
    loc_q = loc_q / norm[..., None]
    if (loc_s <= 0).any():
        raise InputError(path, f"{where}: zero or negative (mirroring) scales at time code "
                               f"{times[np.argmax((loc_s <= 0).any(axis=(1, 2)))]:g}")

    # the skeleton prim in the stage: a virtual parent of the root joints
    xf_rot, xf_pos, xf_scale = _skeleton_placement(path, skel.GetPrim(), times)
    if xf_rot is None:
        xf_rot, xf_pos = quat.identity((t_count,)), np.zeros((t_count, 3))

    def world(lt, lq, ls, x_rot, x_pos):
        """World positions [.., J, 3] and rotations [.., J, 4]; affine for positions, rotations alone for W."""
        lead = lt.shape[:-2]
        pos, rot = np.zeros(lead + (n, 3)), np.zeros(lead + (n, 4))
        lin = np.zeros(lead + (n, 3, 3))  # column-vector world linear maps (rotation and scale)
        x_lin = quat.to_matrix(x_rot) * xf_scale
        for j, p in enumerate(parents):
            p_pos, p_rot, p_lin = ((x_pos, x_rot, x_lin) if p < 0
                                   else (pos[..., p, :], rot[..., p, :], lin[..., p, :, :]))
            pos[..., j, :] = p_pos + np.einsum("...ij,...j->...i", p_lin, lt[..., j, :])
            rot[..., j, :] = quat.mul(p_rot, lq[..., j, :])
            lin[..., j, :, :] = p_lin @ quat.to_matrix(lq[..., j, :]) * ls[..., j, None, :]
        return pos, rot

    rest_pos, rest_rot = world(rest_t, rest_q, rest_s, xf_rot[0], xf_pos[0])
    pos, rot = world(loc_t, loc_q, loc_s, xf_rot, xf_pos)

    # bake the rest rotations out: W' = W Wr⁻¹, L' = W'_parent⁻¹ W', translations in the parent's W' frame
    rot_b = quat.mul(rot, quat.conj(rest_rot)[None])
    offsets = np.array([rest_pos[j] - (rest_pos[p] if p >= 0 else 0.0) for j, p in enumerate(parents)])
    size = max(float(np.ptp(rest_pos, axis=0).max()), 1e-12)
    bvh_joints, values = [], []
    for j, p in enumerate(parents):
        if p < 0:
            lq, lt, moves = rot_b[:, j], pos[:, j], True
        else:
            lq = quat.mul(quat.conj(rot_b[:, p]), rot_b[:, j])
            lt = quat.rotate(quat.conj(rot_b[:, p]), pos[:, j] - pos[:, p])
            moves = bool(np.abs(lt - offsets[j]).max() > POSITION_TOLERANCE * size)
        bvh_joints.append(BvhJoint(names[j], int(p), offsets[j], (_POS_CHANNELS if moves else []) + _ROT_CHANNELS))
        if moves:
            values.append(lt)
        values.append(np.degrees(quat.to_euler(lq, "xyz")))
    motion = BvhMotion(bvh_joints, 1.0 / fps, np.concatenate(values, axis=1), os.fspath(path))
    if not np.isfinite(motion.values).all():
        raise InputError(path, f"{where}: non-finite joint transforms")
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage)) if UsdGeom.StageHasAuthoredMetersPerUnit(stage) else None
    return UsdSkelMotion(motion, fps, mpu, str(UsdGeom.GetStageUpAxis(stage)), str(skel.GetPath()),
                         str(anim.GetPath()), (float(times[0]), float(times[-1])))
