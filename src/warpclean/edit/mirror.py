"""Mirror a clip left to right: the motion as the performer's mirror image would perform it (a prior's training
set doubles that way, `warpclean.prior.training_set`).

World Y (the character's left in its rest pose) is negated: positions y -> -y, and a rotation R becomes M R M with
M = diag(1, -1, 1), which for a quaternion (x, y, z, w) is (-x, y, -z, w). Each body takes the rotation of its
mirror partner (left_* <-> right_*), so the mirrored clip's bodies are the reflected clip's, with sides swapped;
this holds for a character whose two sides are reflections of each other (`mirror_pairs` checks it).
"""

from __future__ import annotations

import numpy as np

from ..character import Character
from ..clip import Clip

SIDES = (("left_", "right_"), ("right_", "left_"))


def mirror_pairs(ch: Character) -> np.ndarray:
    """Per body, the index of its mirror partner (itself for the middle bodies); ValueError when a side's body has no
    partner or the partners' offsets are not reflections of each other."""
    names = [b.name for b in ch.bodies]
    partner = np.arange(len(names))
    for i, name in enumerate(names):
        for side, other in SIDES:
            if name.startswith(side):
                twin = other + name[len(side):]
                if twin not in names:
                    raise ValueError(f"cannot mirror {ch.name}: {name} has no {twin}")
                partner[i] = names.index(twin)
    offsets = ch.offsets * [1.0, -1.0, 1.0]
    if not np.allclose(offsets, ch.offsets[partner], atol=1e-6):
        raise ValueError(f"cannot mirror {ch.name}: its left and right bodies are not placed as reflections")
    return partner


def reflect_quat(q: np.ndarray) -> np.ndarray:
    """M R M for M = diag(1, -1, 1), on quaternions [..., 4] (x y z w)."""
    return np.asarray(q, np.float64) * [-1.0, 1.0, -1.0, 1.0]


def mirror_clip(clip: Clip) -> Clip:
    """A copy of `clip` with every character mirrored left to right (see the module); props are reflected too."""
    out = clip.copy()
    for m in out.characters:
        partner = mirror_pairs(m.character)
        m.root_pos_w[:] = m.root_pos_w * [1.0, -1.0, 1.0]
        m.root_rot_w[:] = reflect_quat(m.root_rot_w)
        m.joint_rot_b[:] = reflect_quat(m.joint_rot_b[:, partner])
    for p in out.props:
        p.pos_w[:] = p.pos_w * [1.0, -1.0, 1.0]
        p.rot_w[:] = reflect_quat(p.rot_w)
    out.name = f"{clip.name}_mirrored" if clip.name else clip.name
    return out
