"""The collision-shape table every analysis kernel reads, as one Warp struct.

Z up, metres. Shape s sits on body body[s] of character character[s]; p0_b-p1_b is its capsule-fit segment in the
body frame (`Shape.capsule_fit`: a sphere has p0 == p1, a box's centre is the segment's midpoint) with radius
radius[s]; kind[s] is SHAPE_SEGMENT or SHAPE_BOX, and half_extents[s] is zero except for boxes (axis-aligned in
their body's frame). The shapes of character c are [char_shape_start[c], char_shape_start[c + 1]).
"""

import numpy as np
import warp as wp

SHAPE_SEGMENT = 0  # sphere or capsule: segment p0-p1 with a radius
SHAPE_BOX = 1  # box with half extents, axis-aligned in its body's frame, centred at the midpoint of p0-p1


# One table, one kernel argument: the parallel per-shape arrays travel together, so no kernel signature or launch
# can drop, reorder or mismatch one of them.
@wp.struct
class ShapeArrays:
    character: wp.array[wp.int32]  # [S] character index (not `char`: the field names are C++ names)
    body: wp.array[wp.int32]  # [S] body index within its character
    kind: wp.array[wp.int32]  # [S] SHAPE_SEGMENT or SHAPE_BOX
    p0_b: wp.array[wp.vec3]  # [S] capsule-fit segment start, body frame, m
    p1_b: wp.array[wp.vec3]  # [S] capsule-fit segment end, body frame, m
    radius: wp.array[float]  # [S] capsule-fit radius, m
    half_extents: wp.array[wp.vec3]  # [S] box half extents (zero for other kinds), m
    char_shape_start: wp.array[wp.int32]  # [C + 1] first shape of each character, then S


def shape_arrays(character, body, kind, p0_b, p1_b, radius, half_extents, char_shape_start, device) -> ShapeArrays:
    """Upload a shape table given as NumPy arrays (shapes above; float64 is rounded to float32)."""
    i32 = lambda x: wp.array(np.asarray(x, np.int32).reshape(-1), dtype=wp.int32, device=device)  # noqa: E731
    v3 = lambda x: wp.array(np.asarray(x, np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)  # noqa: E731
    table = ShapeArrays()
    table.character, table.body, table.kind = i32(character), i32(body), i32(kind)
    table.p0_b, table.p1_b, table.half_extents = v3(p0_b), v3(p1_b), v3(half_extents)
    table.radius = wp.array(np.asarray(radius, np.float32).reshape(-1), dtype=float, device=device)
    table.char_shape_start = i32(char_shape_start)
    return table
