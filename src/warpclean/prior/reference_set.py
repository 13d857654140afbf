"""Several clips' references one after the other in one `Reference`, for training one policy on all of them.

The env indexes its reference by frame, so the clips are laid end to end along the frame axis, each built alone by
`build_reference` (its own velocities, penetration depth rho_t, start frames and a tail past its end) and each
episode kept to the clip it started in (`Reference.episode_last`): it times out where its clip's tail still holds
the future frames the observation reads, so no kernel ever reads across into the next clip.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import torch
import warp as wp

from ..env.reference import Reference
from ..env.reference_math import ReferenceArrays

# device arrays of one frame per row (or one row of the stacked characters), laid end to end as they are
_FRAME_ARRAYS = ("root_pos", "start_root_pos", "root_rot", "root_lin_vel", "root_ang_vel", "q", "qd", "body_pos",
                 "body_rot", "body_lin_vel", "body_ang_vel", "rho", "pose_weight")


def _unsupported(ref: Reference) -> str | None:
    """Why a clip's reference cannot go into a set, or None."""
    if ref.num_characters != 1:
        return f"{ref.num_characters} characters (a prior tracks one)"
    if ref.num_props:
        return "props (a prior tracks the character alone)"
    if ref.target_offset is not None or ref.pd_base_q is not None or ref.frame_weight is not None:
        return "a re-clean's reference (feed-forward, PD base or key weights)"
    if ref.start_prob is not None or ref.episode_last is not None:
        return "weighted starts or a set of its own"
    if ref.observed_body_pos is not ref.body_pos:
        return "an observed clip of its own"
    return None


def concatenate_references(refs: list[Reference], names: list[str], reach: int) -> tuple[Reference, list[dict]]:
    """One `Reference` of `refs` (one character each, the same character and control rate) laid end to end, and per
    clip {"name", "first", "last", "played"}: its first frame in the set, the last an episode in it may reach, its
    own frames. reach: how many frames past its current one an episode reads (the observation's furthest future
    frame, the PD base's next one); each clip's reference must hold that many frames past its own end (`tail_s`), or
    its episodes stop that much short of its end."""
    if not refs:
        raise ValueError("a reference set needs at least one clip")
    if len(names) != len(refs):
        raise ValueError(f"{len(names)} names for {len(refs)} references")
    for name, ref in zip(names, refs):
        if why := _unsupported(ref):
            raise ValueError(f"{name}: cannot go into a reference set: {why}")
    if len({r.fps for r in refs}) != 1 or len({r.asset for r in refs}) != 1:
        raise ValueError("the clips of a reference set need one control rate and one character asset")
    device = refs[0].q.device
    offsets = np.concatenate([[0], np.cumsum([r.frames for r in refs])])
    total = int(offsets[-1])
    segments, last = [], np.zeros(total, np.int64)
    for k, (name, ref) in enumerate(zip(names, refs)):
        first = int(offsets[k])
        end = first + max(ref.frames - 1 - reach, min(1, ref.frames - 1))  # its future frames still its own
        last[first:first + ref.frames] = end
        segments.append({"name": name, "first": first, "last": int(end), "played": int(ref.played_frames)})

    def joined(name: str) -> wp.array:
        parts = [getattr(r, name) for r in refs]
        return wp.array(np.concatenate([p.numpy() for p in parts]), dtype=parts[0].dtype, device=device)

    def frames_of(name: str) -> torch.Tensor:  # start frames in the set, each clip's own only where it may start
        return torch.cat([getattr(r, name) + int(offsets[k]) for k, r in enumerate(refs)])

    host = ReferenceArrays(refs[0].host.fps, **{f.name: np.concatenate([getattr(r.host, f.name) for r in refs])
                                                for f in fields(ReferenceArrays) if f.name != "fps"})
    arrays = {name: joined(name) for name in _FRAME_ARRAYS}
    last_t = torch.as_tensor(last)

    def playable(frames: torch.Tensor) -> torch.Tensor:  # an episode needs a frame to play
        return frames[last_t[frames] > frames]

    return Reference(
        frames=total, fps=refs[0].fps, num_characters=1, host=host,
        rho_host=np.concatenate([r.rho_host for r in refs], axis=1), asset=refs[0].asset,
        observed_body_pos=arrays["body_pos"], observed_body_lin_vel=arrays["body_lin_vel"],
        start_frames=playable(frames_of("start_frames")),
        resolvable_frames=playable(frames_of("resolvable_frames")), props=[], num_props=0,
        played_frames=total, episode_last=last_t, **arrays), segments
