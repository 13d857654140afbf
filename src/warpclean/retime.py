"""A clip over time: resampled to another frame rate (e.g. a 120 fps capture to the 30 Hz control rate; SLERP for
rotations), or carried on past its last frame at its last velocity. Clip-level maths the env, training and the
clip edits share."""

from __future__ import annotations

import numpy as np

from . import quat
from .clip import Clip


def resampled_frame_count(frames: int, clip_fps: float, fps: float) -> int:
    """Frames of a `frames`-frame clip at `clip_fps` resampled to `fps` over the same span (`resample`)."""
    return int(np.floor((frames - 1) / clip_fps * fps + 1e-9)) + 1


def extend_past_end(clip: Clip, frames: int) -> Clip:
    """`clip` with `frames` more frames after its last: every track carried on at its last frame's velocity (root
    and prop positions linearly, root, joint and prop rotations at their last angular velocity), the original
    frames untouched. What a training plays past the clip's end, so that its last frame is not an episode's last
    (`TerminationCfg.tail_s`)."""
    if frames <= 0:
        return clip
    if clip.frames < 2:
        raise ValueError("a clip of one frame has no velocity to carry on")
    k = np.arange(1.0, frames + 1.0)

    def positions(p: np.ndarray) -> np.ndarray:
        return np.concatenate([p, p[-1] + k[:, None] * (p[-1] - p[-2])])

    # to_rotvec takes the shorter way, so the quaternions' signs need no alignment (and the originals keep theirs)
    def world_rotations(q: np.ndarray) -> np.ndarray:  # [T, 4]: the last world-frame turn per frame, k times
        step = quat.to_rotvec(quat.mul(q[-1], quat.conj(q[-2])))
        return np.concatenate([q, quat.mul(quat.from_rotvec(k[:, None] * step), q[-1])])

    def local_rotations(q: np.ndarray) -> np.ndarray:  # [T, B, 4]: each joint's last turn in its own frame
        step = quat.to_rotvec(quat.mul(quat.conj(q[-2]), q[-1]))  # [B, 3]
        turn = quat.from_rotvec(k[:, None, None] * step[None])  # [K, B, 4]
        return np.concatenate([q, quat.mul(np.broadcast_to(q[-1], turn.shape), turn)])

    out = clip.copy()
    for motion in out.characters:
        motion.root_pos_w = positions(motion.root_pos_w)
        motion.root_rot_w = world_rotations(motion.root_rot_w)
        motion.joint_rot_b = local_rotations(motion.joint_rot_b)
    for prop in out.props:
        prop.pos_w = positions(prop.pos_w)
        prop.rot_w = world_rotations(prop.rot_w)
    out.meta = dict(clip.meta, extended_past_end=frames)
    return out


def resample(clip: Clip, fps: float) -> Clip:
    """The clip sampled at `fps` over the same time span: frame k at time k / fps, for k / fps <= (T - 1) / clip.fps.

    Positions interpolate linearly, rotations by SLERP (shorter arc) between the two neighbouring input frames;
    props' trajectories the same way.
    """
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    t_in = clip.frames
    n = resampled_frame_count(t_in, clip.fps, fps)
    u = np.arange(n) / fps * clip.fps  # position in input frames
    i0 = np.minimum(np.floor(u + 1e-9).astype(int), t_in - 1)
    i1 = np.minimum(i0 + 1, t_in - 1)
    w = np.clip(u - i0, 0.0, 1.0)
    out = clip.copy()
    out.fps = float(fps)
    for c_out, c in zip(out.characters, clip.characters):
        c_out.root_pos_w = (1.0 - w)[:, None] * c.root_pos_w[i0] + w[:, None] * c.root_pos_w[i1]
        c_out.root_rot_w = quat.slerp(c.root_rot_w[i0], c.root_rot_w[i1], w)
        wj = np.repeat(w[:, None], c.joint_rot_b.shape[1], axis=1)
        c_out.joint_rot_b = quat.slerp(c.joint_rot_b[i0], c.joint_rot_b[i1], wj)
    for p_out, p in zip(out.props, clip.props):
        p_out.pos_w = (1.0 - w)[:, None] * p.pos_w[i0] + w[:, None] * p.pos_w[i1]
        p_out.rot_w = quat.slerp(p.rot_w[i0], p.rot_w[i1], w)
    out.meta = dict(clip.meta, resampled_from_fps=clip.fps)
    return out
