"""Put a (refined) clip back onto the skeleton it was imported from: the inverse of `retarget`.

`warpclean export REFINED.usda --onto SOURCE.bvh -o OUT.bvh` writes the source BVH's own hierarchy (names, OFFSETs,
channels, rotation orders, units, axes) with the refined motion in its channels, so an animator gets their rig back.

How, as a change applied to the source rather than a rebuild of it:
1. The source is imported again exactly as the clip was (`import_motion` with the clip's recorded trim, units and
   joint map): the raw motion R on our humanoid, frame for frame. Its forward kinematics gives our bodies' world
   rotations W_b; the refined clip's gives W'_b.
2. Each of our bodies changed by D_b = W'_b W_b⁻¹ in world; in the source's axes that is C⁻¹ D_b C (C: source axes
   -> ours, the import's rule: up = hips -> head, left = right hip -> left hip, in the zero pose). The source joint
   mapped to body b gets the world rotation G'_j = C⁻¹ D_b C G_j.
3. Joints are solved parents first. A mapped joint's local rotation is G'_parent⁻¹ G'_j; every other joint (fingers,
   toes, extra spine or neck joints, clavicles, twist bones) keeps its local channels from the source and follows
   its parent. Where nothing changed (D_b = identity) every channel comes back as it was.
4. The root: our pelvis sits at the source's hip-joint centre scaled by the leg-length ratio (`retarget`), so the
   hip centre moves by C⁻¹ (p'_pelvis - p_pelvis) / scale; the root's position channels are shifted so that, with
   the new rotations, the hip centre lands there.
Rotation channels are converted to the joint's own Euler order, choosing per frame the solution (of the two, and
the 2π turns) closest to the source's own angles, so unchanged channels keep their values and curves stay smooth.
A joint with fewer than three rotation channels cannot take an arbitrary rotation: it passes through unchanged (and
is reported). Only the clip's frames are written (the import's trim: e.g. CMU's T-pose frame 0 stays out).
A BVH of warpclean's own skeleton (what `warpclean export` writes) goes back the same way, with C the export's axis
map and the root joint as the anchor.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import quat
from ..atomic import atomic_path, check_output_path
from ..clip import Clip
from ..errors import InputError
from ..kinematics import body_transforms
from .bvh import BvhMotion, format_bvh, read_bvh
from .importers import _P, import_motion
from .retarget import _snap_axis


@dataclass
class OntoResult:
    """What `retarget_onto` did."""

    bvh: BvhMotion
    mapped: dict[str, str]  # our body -> the source joint it drove
    passed_through: list[str] = field(default_factory=list)  # source joints kept as they were
    notes: list[str] = field(default_factory=list)


def _select(clip: Clip, character: str | None):
    if character is None:
        if len(clip.characters) != 1:
            names = ", ".join(c.name for c in clip.characters)
            raise InputError(clip.source, f"clip has {len(clip.characters)} characters ({names}); a BVH holds one: "
                                          "choose one with --character")
        return clip.characters[0]
    found = [c for c in clip.characters if c.name == character]
    if not found:
        raise InputError(clip.source, f"no character {character!r} in the clip")
    return found[0]


def source_axes(bvh: BvhMotion, mapping: dict[str, int]) -> np.ndarray:
    """C [3, 3] taking source vectors onto ours (v_ours = C v_src), by the import's rule (see `retarget`)."""
    rest = bvh.rest_positions()
    lt, rt = mapping["left_thigh"], mapping["right_thigh"]
    up = _snap_axis(rest[mapping["head"]] - 0.5 * (rest[lt] + rest[rt]))
    left = _snap_axis(rest[lt] - rest[rt], exclude=up)
    return np.stack([np.cross(left, up), left, up])


def euler_near(q: np.ndarray, order: str, reference: np.ndarray) -> np.ndarray:
    """Euler angles (rad) [T, 3] of q [T, 4] in `order`, per frame the solution closest to `reference` [T, 3]."""
    a = quat.to_euler(q, order)
    b = np.stack([a[..., 0] + np.pi, np.pi - a[..., 1], a[..., 2] + np.pi], axis=-1)  # the other solution
    best, cost = None, None
    for sol in (a, b):
        sol = sol + 2 * np.pi * np.round((reference - sol) / (2 * np.pi))
        c = np.abs(sol - reference).sum(axis=-1)
        if best is None:
            best, cost = sol, c
        else:
            take = c < cost
            best = np.where(take[..., None], sol, best)
            cost = np.where(take, c, cost)
    return best


def retarget_onto(refined: Clip, source: str | os.PathLike, character: str | None = None) -> OntoResult:
    """The refined motion on the source BVH's skeleton (module docstring). InputError (naming the file) when the
    clip did not come from this BVH: frame count, fps or joint map do not fit."""
    path = Path(source)
    motion = _select(refined, character)
    meta = refined.meta
    bvh_full = read_bvh(path)
    start, end = (meta.get("trim") or [0, bvh_full.frames])[:2]
    if meta.get("importer") not in (None, "bvh"):
        raise InputError(refined.source, f"the clip was imported from {meta.get('importer')}, not a BVH: "
                                         "--onto needs the BVH it came from")
    if not (0 <= start < end <= bvh_full.frames):
        raise InputError(path, f"the clip was cut from frames [{start}, {end}), but the BVH has {bvh_full.frames}")
    bvh = bvh_full.trimmed(start, end)
    if bvh.frames != motion.frames:
        raise InputError(path, f"the BVH has {bvh.frames} frames in [{start}, {end}), the clip {motion.frames}: "
                               "not the source of this clip")
    fps = 1.0 / bvh.frame_time
    if abs(fps - refined.fps) > 0.01 * refined.fps:
        raise InputError(path, f"the BVH is {fps:g} fps, the clip {refined.fps:g} fps: not the source of this clip")

    joint_map = meta.get("joint_map") if not meta.get("own_skeleton") else None
    if joint_map:
        missing = [j for j in joint_map.values() if j not in bvh.names]
        if missing:
            raise InputError(path, f"joints {missing[:4]} of the clip's joint map are not in this BVH: not the "
                                   "source of this clip")
    units = meta.get("units_m") if meta.get("units_given") else None
    raw = import_motion(path, units=units, joint_map=joint_map, start=start, end=end)
    raw_motion = raw.characters[0]
    own = bool(raw.meta.get("own_skeleton"))
    names = bvh.names
    if own:
        mapping = {n: names.index(n) for n in motion.character.body_names}
        c_mat = _P.T  # the export's map v_bvh = P v_ours, inverted
        scale = float(raw.meta["units_m"])
        anchor = [mapping[motion.character.body_names[0]]]
    else:
        mapping = {b: names.index(j) for b, j in raw.meta["joint_map"].items()}
        c_mat = source_axes(bvh, mapping)
        scale = float(raw.meta["scale_m_per_unit"])
        anchor = [mapping["left_thigh"], mapping["right_thigh"]]
    return OntoResult(*_apply(bvh, raw_motion, motion, mapping, c_mat, scale, anchor))


def _apply(bvh: BvhMotion, raw, refined, mapping: dict[str, int], c_mat: np.ndarray, scale: float,
           anchor: list[int]):
    """New channel values for `bvh` that carry the change from `raw` to `refined` (both on our humanoid)."""
    t = bvh.frames
    body_names = raw.character.body_names
    c_q = quat.from_matrix(c_mat)
    _, w_raw = body_transforms(raw, "cpu")
    _, w_ref = body_transforms(refined, "cpu")
    delta = quat.mul(w_ref, quat.conj(w_raw))  # [T, B, 4], our axes
    delta_src = quat.mul(quat.mul(quat.conj(c_q), delta), c_q)  # the same turns in the source's axes
    by_joint = {}
    for b, j in mapping.items():
        by_joint.setdefault(j, body_names.index(b))

    pos_src, rot_src = bvh.world_transforms()
    local = bvh.local_rotations()
    cols = bvh.channel_columns()
    values = bvh.values.copy()
    new_world = np.empty_like(rot_src)
    passed, notes = [], []
    for j, joint in enumerate(bvh.joints):
        parent_w = new_world[:, joint.parent] if joint.parent >= 0 else quat.identity((t,))
        rot_cols = [c for c, name in zip(cols[j], joint.channels) if name.endswith("rotation")]
        if j in by_joint and len(rot_cols) == 3:
            target = quat.mul(delta_src[:, by_joint[j]], rot_src[:, j])
            q = quat.mul(quat.conj(parent_w), target)
            new_world[:, j] = target
            values[:, rot_cols] = np.degrees(euler_near(q, joint.rotation_order,
                                                        np.radians(bvh.values[:, rot_cols])))
        else:
            if j in by_joint:
                notes.append(f"{joint.name} has {len(rot_cols)} rotation channels, not 3: passed through unchanged")
            passed.append(joint.name)
            new_world[:, j] = quat.mul(parent_w, local[:, j])

    # root: move the anchor (hip-joint centre, or our own root joint) by the pelvis' change, in source units
    root = next(j for j, joint in enumerate(bvh.joints) if joint.parent < 0)
    pos_cols = {name[0]: c for c, name in zip(cols[root], bvh.joints[root].channels) if name.endswith("position")}
    shift_target = (refined.root_pos_w - raw.root_pos_w) @ c_mat / scale  # C⁻¹ = Cᵀ, row vectors
    anchor_old = pos_src[:, anchor].mean(axis=1)
    moved = BvhMotion(bvh.joints, bvh.frame_time, values, bvh.source)
    anchor_new = moved.world_transforms()[0][:, anchor].mean(axis=1)
    shift = anchor_old + shift_target - anchor_new
    if set(pos_cols) == {"X", "Y", "Z"}:
        for k, axis in enumerate("XYZ"):
            values[:, pos_cols[axis]] += shift[:, k]
    elif np.abs(shift).max() * scale > 1e-6:
        notes.append(f"root joint {bvh.joints[root].name} has no X/Y/Z position channels: the root's change "
                     f"(up to {np.abs(shift).max() * scale:.3f} m) is left out")
    out = BvhMotion(bvh.joints, bvh.frame_time, values, bvh.source)
    mapped = {b: bvh.names[j] for b, j in mapping.items() if bvh.names[j] not in passed}
    return out, mapped, passed, notes


def export_onto(refined: Clip, source: str | os.PathLike, path: str | os.PathLike, force: bool = False,
                character: str | None = None) -> OntoResult:
    """Write the refined motion on the source BVH's skeleton at `path` (atomic; existing refused unless force)."""
    path = check_output_path(path, force)
    result = retarget_onto(refined, source, character)
    text = format_bvh(result.bvh, decimals=6)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return result
