"""Tile a looping clip (DeepMimic's "Loop": "wrap") to a longer one, cycle after cycle.

Capture of a cyclic motion (a walk, a run) is often a single cycle; cleaning and benchmarking want several seconds.
Each cycle starts where the previous one ended (root position and heading carried on), and the small pose jump at
each seam is blended in over the end of the cycle, so the tiled clip has no teleport and no pop.
"""

from __future__ import annotations

import numpy as np

from .. import quat
from ..clip import CharacterMotion, Clip
from ..curves import smoothstep

SEAM_BLEND_S = 0.1
"""Blend over the last 0.1 s of each cycle: three frames at 30 fps, short enough to leave the cycle's own motion."""


def loop_clip(clip: Clip, seconds: float, seam_blend_s: float = SEAM_BLEND_S) -> Clip:
    """Tile a looping clip to at least `seconds`: cycle k+1 starts where cycle k's last frame is (root position and
    heading), the duplicate frame dropped; each seam's pose jump (last frame vs first) is blended in over the last
    `seam_blend_s` of the cycle. Any other clip (not looping, or already long enough) comes back as it is."""
    if clip.meta.get("loop") != "wrap" or clip.duration >= seconds or clip.frames < 3:
        return clip
    out = clip.copy()
    cycles = int(np.ceil((seconds * clip.fps - 1) / (clip.frames - 1)))
    blend = max(1, int(round(seam_blend_s * clip.fps)))
    for i, m in enumerate(clip.characters):
        t = m.frames
        turn = quat.from_axis_angle([0.0, 0.0, 1.0], float(quat.yaw(m.root_rot_w[-1]) - quat.yaw(m.root_rot_w[0])))
        pos, rot, joint = [], [], []
        r_k, p_k = quat.identity(), m.root_pos_w[0] * [1.0, 1.0, 0.0]  # cycle k's placement of frame 0
        for k in range(cycles):
            last = k == cycles - 1
            n = t if last else t - 1
            rel = m.root_pos_w[:n] - m.root_pos_w[0] * [1.0, 1.0, 0.0]
            cp = quat.rotate(np.broadcast_to(r_k, (n, 4)), rel) + p_k
            cr = m.root_rot_w[:n].copy()  # in cycle 0's frame; placed by r_k below
            cj = m.joint_rot_b[:n].copy()
            if not last:  # blend toward the next cycle's first pose
                w = smoothstep((np.arange(n) - (n - blend)) / blend)
                dj = quat.mul(m.joint_rot_b[0], quat.conj(m.joint_rot_b[-1]))
                cj = quat.mul(quat.slerp(quat.identity((n,) + cj.shape[1:2]), np.broadcast_to(dj, cj.shape),
                                         np.broadcast_to(w[:, None], cj.shape[:2])), cj)
                dr = quat.mul(quat.mul(turn, m.root_rot_w[0]), quat.conj(m.root_rot_w[-1]))
                cr = quat.mul(quat.slerp(quat.identity((n,)), np.broadcast_to(dr, (n, 4)), w), cr)
                cp[:, 2] += w * (m.root_pos_w[0, 2] - m.root_pos_w[-1, 2])
            pos.append(cp)
            rot.append(quat.mul(np.broadcast_to(r_k, (n, 4)), cr))
            joint.append(cj)
            p_k = quat.rotate(r_k, (m.root_pos_w[-1] - m.root_pos_w[0]) * [1.0, 1.0, 0.0]) + p_k
            r_k = quat.mul(turn, r_k)
        joint = quat.continuous(np.concatenate(joint))
        joint[:, 0] = quat.identity((joint.shape[0],))
        out.characters[i] = CharacterMotion(m.name, np.concatenate(pos), quat.continuous(np.concatenate(rot)),
                                            quat.normalize(joint), m.character)
    out.meta = dict(clip.meta, looped={"cycles": cycles, "source_frames": clip.frames, "seam_blend_s": seam_blend_s})
    return out.validate()
