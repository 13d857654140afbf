"""Body transforms of a clip by forward kinematics, computed on device by `warpclean.kernels.transforms`."""

from __future__ import annotations

import numpy as np
import warp as wp

from .clip import CharacterMotion
from .kernels.transforms import forward_kinematics


def body_transforms(motion: CharacterMotion, device: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World positions [T, B, 3] and rotations [T, B, 4] (x y z w) of every body of `motion`, every frame."""
    arrays = body_transforms_wp(motion, device)
    return arrays[0].numpy().astype(np.float64), arrays[1].numpy().astype(np.float64)


def body_transforms_wp(motion: CharacterMotion, device: str | None = None) -> tuple[wp.array, wp.array]:
    """As `body_transforms`, left on the device as Warp arrays [T, B] of vec3 / quat."""
    ch = motion.character
    t, nb = motion.frames, ch.body_count
    parents = wp.array(ch.parents, dtype=wp.int32, device=device)
    offsets = wp.array(ch.offsets.astype(np.float32), dtype=wp.vec3, device=device)
    root_pos = wp.array(motion.root_pos_w.astype(np.float32), dtype=wp.vec3, device=device)
    root_rot = wp.array(motion.root_rot_w.astype(np.float32), dtype=wp.quat, device=device)
    joint_rot = wp.array(motion.joint_rot_b.astype(np.float32), dtype=wp.quat, device=device)
    body_pos = wp.zeros((t, nb), dtype=wp.vec3, device=device)
    body_rot = wp.zeros((t, nb), dtype=wp.quat, device=device)
    wp.launch(forward_kinematics, dim=t, inputs=[parents, offsets, root_pos, root_rot, joint_rot],
              outputs=[body_pos, body_rot], device=device)
    return body_pos, body_rot
