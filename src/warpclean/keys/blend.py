"""Keys into a clip: the raised-cosine blend of each keyed joint towards its keys, and the per-frame and per-joint
weights a re-clean gives the keyed frames and joints (reward, pose error, RSI starts)."""

from __future__ import annotations

import numpy as np

from .. import quat
from ..clip import Clip
from ..errors import InputError
from .io import check_keys
from .layer import JointKeys, KeyLayer, keyable_joints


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
    from ..kinematics import body_transforms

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
