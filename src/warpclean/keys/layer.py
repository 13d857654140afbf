"""A key layer: joint rotations at chosen frames, per character, and how keys are made (from values given at the
command line, or read off an edit of the clip made in a DCC)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import quat
from ..character import HUMANOID, REVOLUTE, SPHERICAL, Character
from ..clip import Clip, pair_characters
from ..errors import InputError


FORMAT_VERSION = 1
KEYS_PRIM = "/Keys"
KEY_PREFIX = "warpclean:key:"
FRAME_TOLERANCE = 1e-6  # a time sample this close to an integer is that frame
LIMIT_SLACK_RAD = 1e-6


@dataclass
class JointKeys:
    """Keys of one joint: frames [K] (int, increasing, unique) and local rotations rot_b [K, 4] (x y z w)."""

    frames: np.ndarray
    rot_b: np.ndarray


@dataclass
class KeyLayer:
    """Keys per character name and joint name, for a clip of `clip_frames` frames at `fps`."""

    fps: float
    clip_frames: int
    keys: dict[str, dict[str, JointKeys]] = field(default_factory=dict)
    clip_name: str = "clip"
    character: Character = HUMANOID
    source: str | None = None

    def key_count(self) -> int:
        return sum(len(k.frames) for joints in self.keys.values() for k in joints.values())

    def keyed_frames(self, character: str | None = None) -> np.ndarray:
        """Every frame that holds a key of some joint of `character` (None: of any character), sorted."""
        all_frames = [k.frames for name, joints in self.keys.items() if character in (None, name)
                      for k in joints.values()]
        return np.unique(np.concatenate(all_frames)) if all_frames else np.zeros(0, int)


def keyable_joints(character: Character = HUMANOID) -> dict[str, int]:
    """Joint name -> body index of the joints a key may set (spherical and revolute)."""
    return {b.joint.name: i for i, b in enumerate(character.bodies) if b.joint.kind in (SPHERICAL, REVOLUTE)}


def _joint_body(character: Character, joint: str, where) -> int:
    joints = keyable_joints(character)
    if joint not in joints:
        raise InputError(where, f"unknown or unkeyable joint {joint!r} (keyable: {', '.join(joints)})")
    return joints[joint]


# --------------------------------------------------------------------------------------------- making keys


def key_rotation(character: Character, joint: str, degrees, where=None) -> np.ndarray:
    """The local rotation (x y z w) of `joint` from angles in degrees: intrinsic X, Y, Z Euler angles for a spherical
    joint (our joints compose X then Y then Z), one angle about the axis for a revolute joint. Angles outside the
    joint's limits are refused: the simulated character could never reach the key."""
    body = _joint_body(character, joint, where)
    j = character.bodies[body].joint
    values = np.asarray(degrees, np.float64).reshape(-1)
    need = 3 if j.kind == SPHERICAL else 1
    if values.size != need:
        raise InputError(where, f"joint {joint!r} ({j.kind}) takes {need} angle{'s' if need > 1 else ''} in degrees, "
                                f"got {values.size}")
    if not np.isfinite(values).all():
        raise InputError(where, f"joint {joint!r}: non-finite angle")
    rad = np.radians(values)
    lo, hi = np.asarray(j.lower), np.asarray(j.upper)
    bad = (rad < lo - LIMIT_SLACK_RAD) | (rad > hi + LIMIT_SLACK_RAD)
    if bad.any():
        i = int(np.argmax(bad))
        axis = "xyz"[i] if need == 3 else "axis"
        raise InputError(where, f"joint {joint!r}: {values[i]:g} deg ({axis}) is outside its limits "
                                f"[{np.degrees(lo[i]):.1f}, {np.degrees(hi[i]):.1f}] deg")
    if j.kind == SPHERICAL:
        return quat.from_euler(rad, "xyz")
    return quat.from_axis_angle(np.asarray(j.axis, np.float64), rad[0])


def _character_name(clip: Clip, name: str | None, where) -> str:
    names = [c.name for c in clip.characters]
    if name is None:
        if len(names) > 1:
            raise InputError(where, f"the clip has several characters ({', '.join(names)}): name one with --character")
        return names[0]
    if name not in names:
        raise InputError(where, f"no character {name!r} in the clip (it has {', '.join(names)})")
    return name


def keys_from_values(clip: Clip, entries, where=None) -> KeyLayer:
    """A key layer for `clip` from (character or None, frame, joint, degrees) entries (see `key_rotation`)."""
    character = clip.characters[0].character
    found: dict[str, dict[str, dict[int, np.ndarray]]] = {}
    for char_name, frame, joint, degrees in entries:
        char_name = _character_name(clip, char_name, where)
        if not (0 <= int(frame) < clip.frames) or int(frame) != frame:
            raise InputError(where, f"frame {frame} is outside the clip's frames 0..{clip.frames - 1}")
        rot = key_rotation(character, joint, degrees, where)
        per_joint = found.setdefault(char_name, {}).setdefault(joint, {})
        if int(frame) in per_joint:
            raise InputError(where, f"joint {joint!r} is keyed twice at frame {frame}")
        per_joint[int(frame)] = rot
    if not found:
        raise InputError(where, "no keys given")
    return KeyLayer(clip.fps, clip.frames, _as_joint_keys(found), clip.name, character)


def _as_joint_keys(found: dict[str, dict[str, dict[int, np.ndarray]]]) -> dict[str, dict[str, JointKeys]]:
    out = {}
    for char_name, joints in found.items():
        out[char_name] = {}
        for joint, by_frame in joints.items():
            frames = np.array(sorted(by_frame), dtype=np.int64)
            out[char_name][joint] = JointKeys(frames, np.array([by_frame[f] for f in frames], np.float64))
    return out


def _same_timing(edited: Clip, base: Clip) -> None:
    """Refuse an edit on other frames: another fps, frame count or first time code (frame i is the same time code
    in both, as when Blender exports the frame range its USD import set)."""
    def span(c: Clip) -> str:
        first = c.start_time_code
        return f"{c.frames} frames at {c.fps:g} fps (time codes {first:g}..{first + c.frames - 1:g})"

    same_frames = edited.frames == base.frames and abs(edited.start_time_code - base.start_time_code) < FRAME_TOLERANCE
    if abs(edited.fps - base.fps) > 1e-6 or not same_frames:
        hint = (f" (Blender's USD import keeps the scene's frame rate: set it to {base.fps:g} fps before exporting)"
                if same_frames else "")
        raise InputError(edited.source, f"{span(edited)}, the base clip {span(base)}: an edit must keep the "
                                        f"timing{hint}")


def keys_from_edit(edited: Clip, base: Clip, tolerance_deg: float = 0.5) -> KeyLayer:
    """The frames and joints where `edited` (e.g. touched up in a DCC) differs from `base` by more than
    `tolerance_deg`, as keys holding the edited rotations. A revolute joint's key keeps only the twist about its axis
    (the joint cannot do anything else). Root edits are not keys (see `root_edit_frames`)."""
    _same_timing(edited, base)
    character = base.characters[0].character
    found: dict[str, dict[str, dict[int, np.ndarray]]] = {}
    tol = np.radians(tolerance_deg)
    largest = (0.0, "", 0)  # radians, joint, frame: named in the refusal
    for motion, ref in pair_characters(edited, base):
        for joint, body in keyable_joints(character).items():
            e = quat.normalize(motion.joint_rot_b[:, body])
            diff = quat.angle(quat.mul(quat.conj(quat.normalize(ref.joint_rot_b[:, body])), e))
            frames = np.flatnonzero(diff > tol)
            if diff.max() > largest[0]:
                largest = (float(diff.max()), joint, int(diff.argmax()))
            if frames.size == 0:
                continue
            j = character.bodies[body].joint
            rot = e[frames]
            if j.kind == REVOLUTE:
                axis = np.asarray(j.axis, np.float64) / np.linalg.norm(j.axis)
                rot = quat.from_axis_angle(np.broadcast_to(axis, rot[:, :3].shape),
                                           2.0 * np.arctan2(rot[:, :3] @ axis, rot[:, 3]))
            found.setdefault(ref.name, {})[joint] = dict(zip(frames.tolist(), rot))  # the base's names
    if not found:
        most = f"; the largest change is {np.degrees(largest[0]):.2g} deg ({largest[1]}, frame {largest[2]})" \
            if largest[1] else ""
        raise InputError(edited.source, f"no keys: no joint differs from the base by more than {tolerance_deg:g} "
                                        f"deg{most}")
    return KeyLayer(base.fps, base.frames, _as_joint_keys(found), base.name, character)


def root_edit_frames(edited: Clip, base: Clip, tolerance_deg: float = 0.5, tolerance_m: float = 1e-3) -> list[int]:
    """Frames where the edit moved or turned a root (which keys cannot carry)."""
    _same_timing(edited, base)
    bad = np.zeros(base.frames, bool)
    for motion, ref in pair_characters(edited, base):
        bad |= np.linalg.norm(motion.root_pos_w - ref.root_pos_w, axis=-1) > tolerance_m
        bad |= quat.angle(quat.mul(quat.conj(quat.normalize(ref.root_rot_w)),
                                   quat.normalize(motion.root_rot_w))) > np.radians(tolerance_deg)
    return np.flatnonzero(bad).tolist()
