"""MPJPE (mean per-joint position error) between two clips of the same character and frames.

Joints are the body origins (each joint sits at its child body's origin), from forward kinematics. Global MPJPE
compares world positions as they are; root-relative MPJPE first subtracts each frame's root (pelvis) position from
both poses (translation alignment, no rotation), and leaves the root itself out since it is then zero in both.
Metres; averaged over frames, joints and characters.
"""

from __future__ import annotations

import numpy as np

from ..clip import Clip
from ..errors import InputError


def _positions(pos, ref) -> tuple[np.ndarray, np.ndarray]:
    """Both as float64 [T, J, 3] of the same shape, or ValueError."""
    pos, ref = np.asarray(pos, np.float64), np.asarray(ref, np.float64)
    if pos.shape != ref.shape or pos.ndim != 3 or pos.shape[-1] != 3:
        raise ValueError(f"positions must both be [T, J, 3], got {pos.shape} and {ref.shape}")
    return pos, ref


def mpjpe(pos: np.ndarray, ref: np.ndarray, root_relative: bool = False, root: int = 0) -> float:
    """Mean over frames and joints of |pos - ref| (m), positions [T, J, 3]; root-relative: root aligned, root left
    out."""
    pos, ref = _positions(pos, ref)
    if root_relative:
        keep = [j for j in range(pos.shape[1]) if j != root]
        pos = pos[:, keep] - pos[:, root:root + 1]
        ref = ref[:, keep] - ref[:, root:root + 1]
    return float(np.linalg.norm(pos - ref, axis=-1).mean())


def clip_mpjpe(clip: Clip, ref: Clip, device: str | None = None) -> dict:
    """{"global_m", "root_relative_m"} of `clip` against `ref` (same frame count and characters, in order)."""
    per = per_character_mpjpe(clip, ref, device)
    return {k: float(np.mean([c[k] for c in per.values()])) for k in ("global_m", "root_relative_m")}


def _check_comparable(clip: Clip, ref: Clip) -> None:
    if clip.frames != ref.frames or len(clip.characters) != len(ref.characters):
        raise InputError(clip.source, f"cannot compare {clip.frames} frames x {len(clip.characters)} characters "
                                      f"with {ref.frames} x {len(ref.characters)}")


def per_character_mpjpe(clip: Clip, ref: Clip, device: str | None = None) -> dict:
    """{character name: {"global_m", "root_relative_m"}} of `clip` against `ref` (characters paired in order)."""
    from ..kinematics import body_transforms

    _check_comparable(clip, ref)
    out = {}
    for i, (m, r) in enumerate(zip(clip.characters, ref.characters)):
        p, q = body_transforms(m, device)[0], body_transforms(r, device)[0]
        out[m.name or f"character_{i}"] = {"global_m": mpjpe(p, q), "root_relative_m": mpjpe(p, q, root_relative=True)}
    return out


def per_body_error(pos: np.ndarray, ref: np.ndarray, root: int = 0) -> np.ndarray:
    """Root-relative error of each body averaged over frames [J] (m), positions [T, J, 3]; the root's entry is 0.
    Where a clip's MPJPE comes from: the mean of the non-root entries is `mpjpe(..., root_relative=True)`."""
    pos, ref = _positions(pos, ref)
    rel = (pos - pos[:, root:root + 1]) - (ref - ref[:, root:root + 1])
    return np.linalg.norm(rel, axis=-1).mean(axis=0)


def per_body_mpjpe(clip: Clip, ref: Clip, device: str | None = None) -> dict:
    """{character name: {body name: root-relative error (m)}} of `clip` against `ref`, root left out: which bodies
    a clip's root-relative MPJPE comes from (an artifact's limb, or the whole pose)."""
    from ..kinematics import body_transforms

    _check_comparable(clip, ref)
    out = {}
    for i, (m, r) in enumerate(zip(clip.characters, ref.characters)):
        err = per_body_error(body_transforms(m, device)[0], body_transforms(r, device)[0])
        out[m.name or f"character_{i}"] = {b.name: float(e) for b, e in zip(m.character.bodies[1:], err[1:])}
    return out
