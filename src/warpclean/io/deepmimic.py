"""DeepMimic motion clips (JSON `{"Loop": ..., "Frames": [[dt, pose...], ...]}`) onto our humanoid.

DeepMimic's character is the one our humanoid is built from, so no retargeting is needed, only a change of axes and
one rest-pose fix:
- Axes: DeepMimic is Y up, X forward, Z to the character's right; we are Z up, X forward, Y left. Our vector is
  M @ theirs with M = Rx(+90°) (x -> x, y -> z, z -> -y); a rotation q becomes M q M⁻¹ (vector part rotated by M).
- Rest pose: DeepMimic's arms hang down (elbow 0.274788 m below the shoulder), ours stretch out along ±Y. With
  A_right = Rx(+90°) (takes our -Y arm onto -Z) and A_left = Rx(-90°), our shoulder is q·A and our elbow A⁻¹·e·A.
  A DeepMimic elbow turns about its local z, which is our -Y, then A⁻¹ makes it our +Z (right) or -Z (left): the
  right elbow angle is DeepMimic's, the left one its negative (our ranges: right [0, 2.79], left [-2.79, 0]).
- Knees turn about DeepMimic's z too, our -Y: our knee angle (about +Y, positive = bent) is minus theirs (their range
  is [-3.14, 0]).
- Wrists are fixed.

Frame durations: every row carries its own dt (the last one is usually 0). When they differ by more than 1 % (as in
`humanoid3d_roll`, which has one doubled frame), the clip is resampled onto a constant rate, 1 / median dt, with linear
root positions and slerped rotations; `meta["resampled"]` says so.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .. import quat
from ..character import HUMANOID
from ..clip import CharacterMotion, Clip
from ..errors import InputError

ROW_LENGTH = 44
CHARACTER_NAME = "Performer"
# (DeepMimic joint, width, our body) in row order after dt, root position (3) and root rotation (4).
LAYOUT = (
    ("chest", 4, "torso"), ("neck", 4, "head"),
    ("right_hip", 4, "right_thigh"), ("right_knee", 1, "right_shin"), ("right_ankle", 4, "right_foot"),
    ("right_shoulder", 4, "right_upper_arm"), ("right_elbow", 1, "right_lower_arm"),
    ("left_hip", 4, "left_thigh"), ("left_knee", 1, "left_shin"), ("left_ankle", 4, "left_foot"),
    ("left_shoulder", 4, "left_upper_arm"), ("left_elbow", 1, "left_lower_arm"),
)
DT_TOLERANCE = 0.01  # relative spread of frame durations accepted as one constant rate

_M = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # DeepMimic vector -> ours
_A = {"right": quat.from_axis_angle([1.0, 0.0, 0.0], math.pi / 2),
      "left": quat.from_axis_angle([1.0, 0.0, 0.0], -math.pi / 2)}


def _axes(q_wxyz: np.ndarray) -> np.ndarray:
    """DeepMimic quaternions (w x y z, their axes) -> ours (x y z w, our axes), normalised."""
    v = q_wxyz[..., 1:4] @ _M.T
    return quat.normalize(np.concatenate([v, q_wxyz[..., :1]], axis=-1))


def _read_frames(path: Path) -> tuple[np.ndarray, dict]:
    if not path.is_file():
        raise InputError(path, "file not found" if not path.exists() else "not a file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(path, "not a text file") from None
    except json.JSONDecodeError as err:
        raise InputError(path, f"malformed JSON at line {err.lineno} column {err.colno}: {err.msg}") from None
    if not isinstance(data, dict) or "Frames" not in data:
        raise InputError(path, "not a DeepMimic clip (no 'Frames' list)")
    rows = data["Frames"]
    if not isinstance(rows, list) or not rows:
        raise InputError(path, "zero frames")
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != ROW_LENGTH:
            n = len(row) if isinstance(row, list) else type(row).__name__
            raise InputError(path, f"frame {i} has {n} values, expected {ROW_LENGTH}")
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in row):
            raise InputError(path, f"frame {i} holds a value that is not a number")
    frames = np.array(rows, dtype=np.float64)
    if not np.isfinite(frames).all():
        raise InputError(path, f"non-finite value in frame {int(np.argwhere(~np.isfinite(frames))[0][0])}")
    return frames, {"loop": str(data.get("Loop", "none"))}


def _frame_rate(path: Path, dt: np.ndarray) -> tuple[float, bool]:
    """fps from the frame durations (all but the last), and whether they vary enough to need resampling."""
    if (dt <= 0).any():
        raise InputError(path, f"frame {int(np.argmax(dt <= 0))} has a duration of {dt[np.argmax(dt <= 0)]:g} s")
    median = float(np.median(dt))
    fps = 1.0 / median
    if abs(fps - round(fps)) < 0.01:  # 0.033332 s -> 30 fps
        fps = float(round(fps))
    return fps, bool(np.abs(dt / median - 1.0).max() > DT_TOLERANCE)


def _resample(times: np.ndarray, fps: float, root_pos: np.ndarray, rots: np.ndarray):
    """Resample [T, ...] samples taken at `times` (s) onto a constant rate: linear positions, slerped rotations."""
    n = int(math.floor((times[-1] - times[0]) * fps + 1e-6)) + 1
    t_new = times[0] + np.arange(n) / fps
    i = np.clip(np.searchsorted(times, t_new, side="right") - 1, 0, len(times) - 2)
    w = np.clip((t_new - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0)
    pos = root_pos[i] + w[:, None] * (root_pos[i + 1] - root_pos[i])
    rot = quat.slerp(rots[i], rots[i + 1], np.broadcast_to(w[:, None], (n, rots.shape[1])))
    return pos, rot


def _rotation(path: Path, frames: np.ndarray, col: int, joint: str, first: int) -> np.ndarray:
    """`_axes` of the quaternion in columns col..col+3, after an InputError on one of (near) zero length, which
    names no rotation: the first such frame (counted in the file) and the joint."""
    q = frames[:, col:col + 4]
    short = np.linalg.norm(q, axis=1) < 1e-6
    if short.any():
        raise InputError(path, f"frame {first + int(np.argmax(short))}: the {joint} rotation quaternion has zero "
                               "length")
    return _axes(q)


def load_deepmimic(path: str | os.PathLike, start: int | None = None, end: int | None = None,
                   name: str | None = None) -> Clip:
    """Read a DeepMimic clip as a Clip on HUMANOID (Z up, metres). `start`/`end` trim rows [start, end) before any
    resampling. Raises InputError naming the file on any problem."""
    path = Path(path)
    frames, meta = _read_frames(path)
    frames = frames[start:end]
    if len(frames) == 0:
        raise InputError(path, f"zero frames after trimming to [{start}, {end})")
    dt = frames[:-1, 0] if len(frames) > 1 else frames[:1, 0]
    fps, varying = _frame_rate(path, dt)

    t = len(frames)
    root_pos = frames[:, 1:4] @ _M.T
    rots = quat.identity((t, HUMANOID.body_count))
    rots[:, 0] = _rotation(path, frames, 4, "root", start or 0)
    col = 8
    for joint, width, body in LAYOUT:
        b = HUMANOID.body_index(body)
        if width == 4:
            q = _rotation(path, frames, col, joint, start or 0)
            if joint.endswith("shoulder"):
                q = quat.mul(q, _A[joint.split("_")[0]])
        elif joint.endswith("knee"):
            q = quat.from_axis_angle([0.0, 1.0, 0.0], -frames[:, col])
        else:  # elbow: right +theta about our +Z, left -theta (see the module docstring)
            sign = 1.0 if joint.startswith("right") else -1.0
            q = quat.from_axis_angle([0.0, 0.0, 1.0], sign * frames[:, col])
        rots[:, b] = q
        col += width

    meta.update(importer="deepmimic", source_frames=t)
    if varying:
        times = np.concatenate([[0.0], np.cumsum(dt)])[:t]
        root_pos, rots = _resample(times, fps, root_pos, quat.continuous(rots))
        meta["resampled"] = f"frame durations vary; resampled {t} frames onto {fps:g} fps ({len(root_pos)} frames)"
    rots = quat.continuous(rots)
    motion = CharacterMotion(CHARACTER_NAME, root_pos, rots[:, 0].copy(), rots)
    motion.joint_rot_b[:, 0] = quat.identity((len(root_pos),))
    clip = Clip(fps, [motion], name or path.stem, os.fspath(path), meta=meta)
    return clip.validate()
