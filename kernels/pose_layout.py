"""Where the body poses of several characters sit in one flattened array, as one Warp struct.

Body poses of every character are flattened character-major: T frames of character 0's bodies, then character 1's,
... (`analysis.artifacts.device_poses`). The pose index of (character c, frame t, body b) is
`char_base[c] + t * char_bodies[c] + b`.
"""

import numpy as np
import warp as wp


# The two per-character arrays travel together as one kernel argument (as `shapes.ShapeArrays` does for the shape
# table), so no kernel signature or launch can drop, swap or mismatch them.
@wp.struct
class PoseLayout:
    char_base: wp.array[wp.int32]  # [C] pose index of character c's frame 0, body 0
    char_bodies: wp.array[wp.int32]  # [C] body count of character c


def pose_layout(char_bodies, frames: int, device) -> PoseLayout:
    """Upload the layout of `frames` frames of characters with `char_bodies` [C] bodies each."""
    bodies = np.asarray(char_bodies, np.int32).reshape(-1)
    base = np.concatenate([[0], np.cumsum(bodies * frames)[:-1]]).astype(np.int32)
    layout = PoseLayout()
    layout.char_base = wp.array(base, dtype=wp.int32, device=device)
    layout.char_bodies = wp.array(bodies, dtype=wp.int32, device=device)
    return layout


@wp.func
def pose_index(layout: PoseLayout, c: int, t: int, b: int) -> int:
    return layout.char_base[c] + t * layout.char_bodies[c] + b
