"""Pops: frames where the capture glitched, the whole body or a limb jumping away for a frame or two and back.

Video pose estimators do this (a lost track, the legs swapped for a frame). A simulated character cannot follow such
a frame, so an episode that reaches it always ends there and the cleanup never gets past it; the analysis finds
them and `repair_pops` bridges them before training.

A frame pops when some body is further than a threshold (`pop_threshold`) from the per-coordinate median of its
positions over a short window around it. The median ignores up to `half_window` outlying frames, and for smooth
motion it stays within a few centimetres of the frame itself (on a monotonic coordinate it is the middle value
exactly), where a second difference would also flag every sharp turn of a fast hand at 30 fps.
"""

from __future__ import annotations

import numpy as np

from .. import quat
from ..clip import Clip


def pop_half_window(fps: float, window_s: float) -> int:
    """Frames on either side of the median window: `window_s` at `fps`, at least 2 (a two-frame glitch)."""
    return max(2, int(round(window_s * fps)))


def pop_threshold(fps: float, half_window: int, floor_m: float, accel_m_s2: float) -> float:
    """Deviation above which a frame pops, m: `floor_m`, or more where the window is long in time, since smooth
    motion accelerating at `accel_m_s2` strays a * (h / fps)^2 / 2 from a window's median (a 30-fps run's foot: 22
    cm; a 16-fps backflip's: 63 cm)."""
    return max(floor_m, 0.5 * accel_m_s2 * (half_window / fps) ** 2)


def pop_deviation(body_pos: np.ndarray, half_window: int) -> np.ndarray:
    """[T] max over bodies of |p_t - median of p over frames t-h..t+h| (per coordinate, the window cut at the clip's
    ends), m, for world body positions [T, B, 3]."""
    pos = np.asarray(body_pos, dtype=np.float64)
    t = pos.shape[0]
    if t < 3:
        return np.zeros(t)
    h = min(half_window, t - 1)
    median = np.empty_like(pos)
    if t > 2 * h:  # a full window has 2h+1 values, an odd count: its median is the middle one once sorted
        windows = np.stack([pos[k:t - 2 * h + k] for k in range(2 * h + 1)])  # [2h+1, T - 2h, B, 3]
        median[h:t - h] = np.sort(windows, axis=0)[h]
    for f in list(range(min(h, t))) + list(range(max(h, t - h), t)):  # the windows the clip's ends cut
        median[f] = np.median(pos[max(f - h, 0):f + h + 1], axis=0)
    return np.linalg.norm(pos - median, axis=-1).max(axis=-1)


def runs_of(mask: np.ndarray) -> list[list[int]]:
    """[start, end) runs of True in a boolean [T] mask (the glitches here, the corruptions' affected frames)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask).astype(np.int8), [0]])))
    return [[int(s), int(e)] for s, e in zip(edges[::2], edges[1::2])]


def frames_text(frames: np.ndarray, limit: int = 8) -> str:
    """"20, 40, 41" (the first `limit` frames, then "...") for the messages that name popping frames."""
    return ", ".join(str(int(f)) for f in frames[:limit]) + (", ..." if len(frames) > limit else "")


def repair_pops(clip: Clip, flags: np.ndarray) -> Clip:
    """A copy of `clip` with each run of flagged frames [T, C] (bool) bridged from the good frames either side: the
    root position linearly, the root and joint rotations by SLERP. A run at the clip's start or end holds the
    nearest good frame. A character flagged everywhere is left as it is (nothing to bridge from)."""
    out = clip.copy()
    flags = np.asarray(flags, bool)
    for c, m in enumerate(out.characters):
        if flags[:, c].all():
            continue
        for a, b in runs_of(flags[:, c]):
            lo, hi = (a - 1 if a > 0 else b), (b if b < m.frames else a - 1)
            w = (np.arange(a, b) - lo) / (hi - lo) if hi != lo else np.zeros(b - a)
            m.root_pos_w[a:b] = (1.0 - w)[:, None] * m.root_pos_w[lo] + w[:, None] * m.root_pos_w[hi]
            m.root_rot_w[a:b] = quat.slerp(np.broadcast_to(m.root_rot_w[lo], (b - a, 4)),
                                           np.broadcast_to(m.root_rot_w[hi], (b - a, 4)), w)
            n = m.joint_rot_b.shape[1]
            m.joint_rot_b[a:b] = quat.slerp(np.broadcast_to(m.joint_rot_b[lo], (b - a, n, 4)),
                                            np.broadcast_to(m.joint_rot_b[hi], (b - a, n, 4)),
                                            np.repeat(w[:, None], n, axis=1))
    return out
