"""Animator keys: a layer of joint rotations at chosen frames, its USD file, and its blend into a clip.

Key layer file (`KEYS.usda`), a stage of its own (sparse samples over `SkelAnimation.rotations` cannot work: that
attribute is one array over all joints, and a stronger layer's samples replace the whole animation)::

    #usda 1.0  (defaultPrim "Keys", timeCodesPerSecond = framesPerSecond = the clip's fps, upAxis Z)
    def Scope "Keys" (customData = {dictionary warpclean = {formatVersion, kind = "keys", clip, clipFrames,
                                                             string[] skeleton = HUMANOID.joint_paths}})
        def Scope "<character>"
            custom quatf warpclean:key:<joint>.timeSamples = {frame: (w, x, y, z), ...}   # keyed frames only

A key is the joint's local rotation (child body in its parent's frame), w x y z at the USD boundary, x y z w here.
Only driven joints (spherical and revolute) can be keyed: the root's motion is the simulation's to find.

Blending (`blend_keys`): per keyed joint, the clip's rotation is SLERPed towards the key pose with weight
w(d) = (1 + cos(pi d / h)) / 2 for |d| < h frames from a key (h = window / 2 * fps), 0 beyond; overlapping windows
take the max weight; between two keys of one joint the key pose is the SLERP of the two (linear in the frame), before
the first and after the last it is that key. Joints without keys and frames outside every window are left exactly as
they were. Frames are integers, 0 .. T-1 of the keyed clip.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import quat
from .atomic import atomic_path, check_output_path
from .character import HUMANOID, REVOLUTE, SPHERICAL, Character
from .clip import Clip
from .errors import InputError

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
    if abs(edited.fps - base.fps) > 1e-6 or edited.frames != base.frames:
        raise InputError(edited.source, f"{edited.frames} frames at {edited.fps:g} fps, the base clip has "
                                        f"{base.frames} at {base.fps:g}: an edit must keep the timing")
    if sorted(c.name for c in edited.characters) != sorted(c.name for c in base.characters):
        raise InputError(edited.source, f"characters {[c.name for c in edited.characters]} differ from the base's "
                                        f"{[c.name for c in base.characters]}")


def keys_from_edit(edited: Clip, base: Clip, tolerance_deg: float = 0.5) -> KeyLayer:
    """The frames and joints where `edited` (e.g. touched up in a DCC) differs from `base` by more than
    `tolerance_deg`, as keys holding the edited rotations. A revolute joint's key keeps only the twist about its axis
    (the joint cannot do anything else). Root edits are not keys (see `root_edit_frames`)."""
    _same_timing(edited, base)
    character = base.characters[0].character
    by_name = {c.name: c for c in base.characters}
    found: dict[str, dict[str, dict[int, np.ndarray]]] = {}
    tol = np.radians(tolerance_deg)
    for motion in edited.characters:
        ref = by_name[motion.name]
        for joint, body in keyable_joints(character).items():
            e = quat.normalize(motion.joint_rot_b[:, body])
            diff = quat.angle(quat.mul(quat.conj(quat.normalize(ref.joint_rot_b[:, body])), e))
            frames = np.flatnonzero(diff > tol)
            if frames.size == 0:
                continue
            j = character.bodies[body].joint
            rot = e[frames]
            if j.kind == REVOLUTE:
                axis = np.asarray(j.axis, np.float64) / np.linalg.norm(j.axis)
                rot = quat.from_axis_angle(np.broadcast_to(axis, rot[:, :3].shape),
                                           2.0 * np.arctan2(rot[:, :3] @ axis, rot[:, 3]))
            found.setdefault(motion.name, {})[joint] = dict(zip(frames.tolist(), rot))
    if not found:
        raise InputError(edited.source, f"no joint differs from the base by more than {tolerance_deg:g} deg: "
                                        "nothing to key")
    return KeyLayer(base.fps, base.frames, _as_joint_keys(found), base.name, character)


def root_edit_frames(edited: Clip, base: Clip, tolerance_deg: float = 0.5, tolerance_m: float = 1e-3) -> list[int]:
    """Frames where the edit moved or turned a root (which keys cannot carry)."""
    _same_timing(edited, base)
    by_name = {c.name: c for c in base.characters}
    bad = np.zeros(base.frames, bool)
    for motion in edited.characters:
        ref = by_name[motion.name]
        bad |= np.linalg.norm(motion.root_pos_w - ref.root_pos_w, axis=-1) > tolerance_m
        bad |= quat.angle(quat.mul(quat.conj(quat.normalize(ref.root_rot_w)),
                                   quat.normalize(motion.root_rot_w))) > np.radians(tolerance_deg)
    return np.flatnonzero(bad).tolist()


# --------------------------------------------------------------------------------------------- USD I/O


def save_keys(layer: KeyLayer, path: str | os.PathLike, force: bool = False) -> Path:
    """Write the key layer as its own USD stage (.usda/.usdc), atomically; refuses an existing file unless force."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    path = check_output_path(path, force)
    if path.suffix.lower() not in (".usda", ".usdc", ".usd"):
        raise InputError(path, "output must end in .usda, .usdc or .usd")
    sdf_layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(sdf_layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(layer.fps)
    stage.SetFramesPerSecond(layer.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(layer.clip_frames - 1)
    root = UsdGeom.Scope.Define(stage, KEYS_PRIM).GetPrim()
    stage.SetDefaultPrim(root)
    root.SetCustomData({"warpclean": {"formatVersion": FORMAT_VERSION, "kind": "keys", "clip": layer.clip_name,
                                      "clipFrames": int(layer.clip_frames),
                                      "skeleton": Vt.StringArray(layer.character.joint_paths)}})
    for char_name, joints in layer.keys.items():
        if not Sdf.Path.IsValidIdentifier(char_name):
            raise InputError(path, f"character name {char_name!r} is not a usable USD prim name")
        prim = UsdGeom.Scope.Define(stage, f"{KEYS_PRIM}/{char_name}").GetPrim()
        for joint, k in joints.items():
            attr = prim.CreateAttribute(KEY_PREFIX + joint, Sdf.ValueTypeNames.Quatf, custom=True)
            for f, q in zip(k.frames, quat.normalize(k.rot_b)):
                attr.Set(Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2])), Usd.TimeCode(float(f)))
    with atomic_path(path) as tmp:
        if not sdf_layer.Export(str(tmp)):
            raise OSError(f"{path}: USD could not write the layer")
    return path


def load_keys(path: str | os.PathLike, character: Character = HUMANOID) -> KeyLayer:
    """Read a key layer written by `save_keys` (or by hand in the same layout). Raises InputError naming the file
    for a missing or unreadable file, a layer that is not a key layer, another skeleton, an unknown joint, a sample
    off the integer frames or a non-finite or zero rotation."""
    from pxr import Tf, Usd

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "key layer not found")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as e:
        raise InputError(path, f"not a readable USD layer ({str(e).strip().splitlines()[0]})") from None
    root = stage.GetDefaultPrim() if stage else None
    info = root.GetCustomData().get("warpclean") if root else None
    if not info or info.get("kind") != "keys":
        raise InputError(path, "not a warpclean key layer (no default prim with warpclean keys customData)")
    skeleton = list(info.get("skeleton") or [])
    if skeleton != list(character.joint_paths):
        raise InputError(path, f"key layer is for another skeleton ({len(skeleton)} joints "
                               f"{', '.join(skeleton[:3])}...), not {character.name}'s {character.body_count} joints")
    layer = KeyLayer(float(stage.GetTimeCodesPerSecond()), int(info.get("clipFrames", 0)), {},
                     str(info.get("clip", "clip")), character, str(path))
    found: dict[str, dict[str, dict[int, np.ndarray]]] = {}
    for prim in root.GetChildren():
        for attr in prim.GetAttributes():
            name = attr.GetName()
            if not name.startswith(KEY_PREFIX):
                continue
            joint = name[len(KEY_PREFIX):]
            _joint_body(character, joint, f"{path}: {prim.GetName()}")
            if not str(attr.GetTypeName()).startswith("quat"):
                raise InputError(path, f"{attr.GetPath()} is {attr.GetTypeName()}, not a quaternion")
            times = attr.GetTimeSamples()
            if not times:
                raise InputError(path, f"{attr.GetPath()} has no time samples")
            per_joint = found.setdefault(prim.GetName(), {}).setdefault(joint, {})
            for t in times:
                if abs(t - round(t)) > FRAME_TOLERANCE:
                    raise InputError(path, f"{attr.GetPath()}: sample at time {t:g} is not on a frame")
                v = attr.Get(t)
                q = np.array([*v.GetImaginary(), v.GetReal()], np.float64)
                n = np.linalg.norm(q)
                if not np.isfinite(q).all() or n < 1e-6:
                    raise InputError(path, f"{attr.GetPath()}: rotation at frame {int(round(t))} is not a rotation")
                per_joint[int(round(t))] = q / n
    if not found:
        raise InputError(path, "key layer holds no keys")
    layer.keys = _as_joint_keys(found)
    return layer


def check_keys(layer: KeyLayer, clip: Clip) -> None:
    """Refuse a key layer that does not fit `clip`: another skeleton or fps, unknown characters, frames outside."""
    where = layer.source
    for motion in clip.characters:
        if motion.character.joint_paths != layer.character.joint_paths:
            raise InputError(where, f"key layer's skeleton differs from character {motion.name!r}'s")
    if abs(layer.fps - clip.fps) > 1e-6:
        raise InputError(where, f"key layer is at {layer.fps:g} fps, the clip at {clip.fps:g}")
    names = [c.name for c in clip.characters]
    for char_name, joints in layer.keys.items():
        if char_name not in names:
            raise InputError(where, f"keys for character {char_name!r}, which the clip does not have "
                                    f"({', '.join(names)})")
        for joint, k in joints.items():
            if k.frames.min() < 0 or k.frames.max() >= clip.frames:
                bad = int(k.frames[(k.frames < 0) | (k.frames >= clip.frames)][0])
                raise InputError(where, f"key of {char_name}/{joint} at frame {bad} is outside the clip's frames "
                                        f"0..{clip.frames - 1}")


# --------------------------------------------------------------------------------------------- blending


def window_weight(key_frames: np.ndarray, frames: int, half_width: float) -> np.ndarray:
    """Max over keys of the raised-cosine window (1 at a key, 0 at |d| >= half_width frames) [frames]."""
    d = np.abs(np.arange(frames)[:, None] - np.asarray(key_frames, np.float64)[None, :])
    if half_width <= 0:
        return (d == 0).any(axis=1).astype(np.float64)
    w = np.where(d < half_width, 0.5 * (1.0 + np.cos(np.pi * np.minimum(d / half_width, 1.0))), 0.0)
    return w.max(axis=1)


def key_pose(k: JointKeys, frames: int) -> np.ndarray:
    """The key rotation at every frame [frames, 4]: held before the first and after the last key, SLERP (linear in
    the frame) between neighbouring keys."""
    t = np.arange(frames)
    i1 = np.clip(np.searchsorted(k.frames, t, side="right"), 1, max(len(k.frames) - 1, 1))
    i0 = i1 - 1
    if len(k.frames) == 1:
        return np.repeat(quat.normalize(k.rot_b[:1]), frames, axis=0)
    span = (k.frames[i1] - k.frames[i0]).astype(np.float64)
    u = np.clip((t - k.frames[i0]) / span, 0.0, 1.0)
    return quat.slerp(k.rot_b[i0], k.rot_b[i1], u)


def blend_weights(layer: KeyLayer, clip: Clip, window_s: float) -> dict[str, dict[str, np.ndarray]]:
    """Per character and keyed joint, the blend weight [T] towards the key pose."""
    half = 0.5 * window_s * clip.fps
    return {c: {j: window_weight(k.frames, clip.frames, half) for j, k in joints.items()}
            for c, joints in layer.keys.items()}


def blend_keys(clip: Clip, layer: KeyLayer, window_s: float = 0.5) -> Clip:
    """`clip` with the keyed poses blended in (module docstring); a new clip, the input is not changed."""
    if window_s < 0 or not np.isfinite(window_s):
        raise InputError(None, f"blend window {window_s:g} s must be >= 0")
    check_keys(layer, clip)
    out = clip.copy()
    weights = blend_weights(layer, clip, window_s)
    bodies = keyable_joints(layer.character)
    for motion in out.characters:
        for joint, k in layer.keys.get(motion.name, {}).items():
            b, w = bodies[joint], weights[motion.name][joint]
            inside = w > 0
            target = key_pose(k, clip.frames)[inside]
            motion.joint_rot_b[inside, b] = quat.slerp(motion.joint_rot_b[inside, b], target, w[inside])
    out.meta = dict(clip.meta, keys={"source": layer.source, "keys": layer.key_count(), "window_s": window_s})
    return out.validate()


def displaced_stance_feet(blended: Clip, base: Clip, layer: KeyLayer, stance: dict[tuple[str, str], np.ndarray],
                          tolerance_m: float = 0.03) -> list[dict]:
    """Keys that move every planted foot: at each keyed frame where `base` has stance feet (`stance[(character,
    foot body)]` [T] bool), the stance foot the blend moved least, when it moved more than `tolerance_m`. The root is
    not keyed, so such a key (a knee bent or a hip turned on the only stance leg) asks for a pose the physics can
    reach only by moving the whole body, and the re-clean will leave the key or the rest of the clip there. One dict
    per such key: character, frame, foot, lift_m (up +), slide_m (horizontal)."""
    from .kinematics import body_transforms

    found = []
    for m, motion in enumerate(blended.characters):
        frames = layer.keyed_frames(motion.name)
        if frames.size == 0:
            continue
        ch = motion.character
        feet = [ch.body_index(foot) for foot in ch.foot_bodies]
        planted = np.stack([stance[(motion.name, foot)] for foot in ch.foot_bodies], axis=1)  # [T, feet]
        moved = body_transforms(motion)[0][:, feet] - body_transforms(base.characters[m])[0][:, feet]  # [T, feet, 3]
        for t in frames:
            on = np.flatnonzero(planted[t])
            if on.size == 0:
                continue  # in flight: nothing planted to keep
            dist = np.linalg.norm(moved[t, on], axis=1)
            least = int(np.argmin(dist))
            if dist[least] > tolerance_m:
                d = moved[t, on[least]]
                found.append({"character": motion.name, "frame": int(t), "foot": ch.foot_bodies[on[least]],
                              "lift_m": round(float(d[2]), 4), "slide_m": round(float(np.hypot(d[0], d[1])), 4)})
    return found


def inside_windows(layer: KeyLayer, clip: Clip, window_s: float) -> np.ndarray:
    """[T] bool: frames some keyed joint of some character blends (weight > 0)."""
    mask = np.zeros(clip.frames, bool)
    for joints in blend_weights(layer, clip, window_s).values():
        for w in joints.values():
            mask |= w > 0
    return mask


def _check_weight(what: str, value: float) -> None:
    """A reward or sampling multiplier: finite and >= 1 (below 1 would weigh the keyed frames or joints less)."""
    if not (value >= 1.0 and np.isfinite(value)):
        raise InputError(None, f"{what} {value:g} must be >= 1")


def key_frame_weight(layer: KeyLayer, clip: Clip, window_s: float, key_weight: float) -> np.ndarray:
    """Reward multiplier per character and frame [M, T]: key_weight at keyed frames, falling to 1 over the blend
    window (the largest over the character's keyed joints), 1 elsewhere."""
    _check_weight("key weight", key_weight)
    out = np.ones((len(clip.characters), clip.frames))
    weights = blend_weights(layer, clip, window_s)
    for m, motion in enumerate(clip.characters):
        for w in weights.get(motion.name, {}).values():
            out[m] = np.maximum(out[m], 1.0 + (key_weight - 1.0) * w)
    return out


def key_pose_weight(layer: KeyLayer, clip: Clip, window_s: float, joint_weight: float) -> np.ndarray:
    """Weight of each body's pose error per character, frame and body [M, T, B]: joint_weight on a keyed joint at
    its keyed frames, falling to 1 over the blend window; 1 elsewhere and on the joints nobody keyed. The whole-frame
    weight (`key_frame_weight`) says *when* the reward matters more; this one says *which joints*: without it one
    keyed elbow is 1 of 14 joints in the pose term, and the policy can trade it away for the others."""
    _check_weight("key joint weight", joint_weight)
    out = np.ones((len(clip.characters), clip.frames, len(layer.character.bodies)))
    bodies = keyable_joints(layer.character)
    weights = blend_weights(layer, clip, window_s)
    for m, motion in enumerate(clip.characters):
        for joint, w in weights.get(motion.name, {}).items():
            out[m, :, bodies[joint]] = 1.0 + (joint_weight - 1.0) * w
    return out


def key_start_weight(layer: KeyLayer, clip: Clip, window_s: float, weight: float) -> np.ndarray:
    """Relative chance [T] that an RSI episode starts at each frame: `weight` from one window width before a blend
    window through its end, 1 elsewhere. A warm-started policy already plays the rest of the clip; episodes that
    start in the lead-up to a key are the ones that learn to reach it (approach included)."""
    _check_weight("key start weight", weight)
    out = np.ones(clip.frames)
    lead = int(np.ceil(window_s * clip.fps))
    for joints in blend_weights(layer, clip, window_s).values():
        for w in joints.values():
            inside = np.flatnonzero(w > 0)
            if inside.size == 0:
                continue
            # each key's window on its own: runs of consecutive windowed frames
            runs = np.split(inside, np.flatnonzero(np.diff(inside) > 1) + 1)
            for run in runs:
                out[max(run[0] - lead, 0): run[-1] + 1] = weight
    return out


def key_errors_deg(clip: Clip, layer: KeyLayer) -> dict[str, float]:
    """Largest angle (deg) between the clip's rotation and the key, per "character/joint", over its keyed frames."""
    bodies = keyable_joints(layer.character)
    by_name = {c.name: c for c in clip.characters}
    out = {}
    for char_name, joints in layer.keys.items():
        motion = by_name[char_name]
        for joint, k in joints.items():
            rot = quat.normalize(motion.joint_rot_b[k.frames, bodies[joint]])
            out[f"{char_name}/{joint}"] = float(np.degrees(quat.angle(quat.mul(quat.conj(k.rot_b), rot))).max())
    return out
