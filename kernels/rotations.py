"""Quaternion and Euler-angle helpers for the tracking kernels (pure `@wp.func`s, float32).

Quaternions x y z w. Spherical joints use intrinsic X-Y-Z Euler angles, q = Rx(a) Ry(b) Rz(c): Newton's D6 joint with
three angular axes, and `warpclean.quat.from_euler(angles, "xyz")` on the host.

XYZ Euler angles have two solutions for every rotation, (a, b, c) and (a + pi, pi - b, c + pi) (up to 2 pi), and a
one-parameter family at b = +-pi/2 (gimbal lock). The hips of our humanoid flex past 90 degrees (hip Y range -140 to
60 degrees), so they cross b = -pi/2 and use the second solution: picking the principal branch (|b| <= pi/2) alone
would flip the hip by 180 degrees about X and Z. `quat_to_euler_xyz_near` therefore returns the solution nearest a
given reference triple (the reference joint coordinates).
"""

import warp as wp

PI = wp.constant(3.14159265358979)
TWO_PI = wp.constant(6.28318530717959)
# Below this |cos b| the X and Z angles are not separable in float32: use the gimbal-lock branch.
GIMBAL_COS = wp.constant(1.0e-4)


@wp.func
def wrap_angle(x: float) -> float:
    """x wrapped to [-pi, pi)."""
    return x - TWO_PI * wp.floor((x + PI) / TWO_PI)


@wp.func
def nearest_angle(x: float, ref: float) -> float:
    """The 2 pi-equivalent of x nearest ref."""
    return ref + wrap_angle(x - ref)


@wp.func
def euler_xyz_to_quat(e: wp.vec3) -> wp.quat:
    """q = Rx(e[0]) * Ry(e[1]) * Rz(e[2]) (intrinsic X, then Y, then Z)."""
    qx = wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), e[0])
    qy = wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), e[1])
    qz = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), e[2])
    return qx * qy * qz


@wp.func
def _dist2(e: wp.vec3, ref: wp.vec3) -> float:
    d = e - ref
    return wp.dot(d, d)


@wp.func
def quat_to_euler_xyz_near(q: wp.quat, ref: wp.vec3) -> wp.vec3:
    """XYZ Euler angles of q nearest `ref` (each angle taken as its 2 pi-equivalent nearest ref's)."""
    r = wp.quat_to_matrix(wp.normalize(q))
    cos_b = wp.sqrt(r[0, 0] * r[0, 0] + r[0, 1] * r[0, 1])
    if cos_b < GIMBAL_COS:
        # b = +-pi/2: R = Ry(+-pi/2) Rz(s) with s = a + c (b > 0) or s = c - a (b < 0); split s nearest ref.
        s = wp.atan2(r[1, 0], r[1, 1])
        b = nearest_angle(wp.sign(r[0, 2]) * 0.5 * PI, ref[1])
        if r[0, 2] > 0.0:
            d = wrap_angle(s - (ref[0] + ref[2]))
            return wp.vec3(ref[0] + 0.5 * d, b, ref[2] + 0.5 * d)
        d = wrap_angle(s - (ref[2] - ref[0]))
        return wp.vec3(ref[0] - 0.5 * d, b, ref[2] + 0.5 * d)
    a0 = wp.atan2(-r[1, 2], r[2, 2])
    b0 = wp.atan2(r[0, 2], cos_b)
    c0 = wp.atan2(-r[0, 1], r[0, 0])
    e1 = wp.vec3(nearest_angle(a0, ref[0]), nearest_angle(b0, ref[1]), nearest_angle(c0, ref[2]))
    e2 = wp.vec3(nearest_angle(a0 + PI, ref[0]), nearest_angle(PI - b0, ref[1]), nearest_angle(c0 + PI, ref[2]))
    if _dist2(e2, ref) < _dist2(e1, ref):
        return e2
    return e1


@wp.func
def quat_exp(v: wp.vec3) -> wp.quat:
    """Exponential map: rotation vector (axis * angle, rad) -> unit quaternion."""
    angle = wp.length(v)
    if angle < 1.0e-8:
        return wp.normalize(wp.quat(0.5 * v[0], 0.5 * v[1], 0.5 * v[2], 1.0))
    return wp.quat_from_axis_angle(v / angle, angle)


@wp.func
def quat_angle(q: wp.quat) -> float:
    """Rotation angle of q in [0, pi]."""
    s = wp.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    return 2.0 * wp.atan2(s, wp.abs(q[3]))


@wp.func
def slerp_short(q0: wp.quat, q1: wp.quat, t: float) -> wp.quat:
    """Spherical interpolation from q0 (t = 0) to q1 (t = 1) along the shorter arc."""
    d = wp.dot(q0, q1)
    sgn = float(1.0)
    if d < 0.0:
        sgn = -1.0
    d = wp.min(sgn * d, 1.0)
    theta = wp.acos(d)
    s = wp.sin(theta)
    w0 = 1.0 - t
    w1 = t
    if s > 1.0e-6:
        w0 = wp.sin((1.0 - t) * theta) / s
        w1 = wp.sin(t * theta) / s
    return wp.normalize(w0 * q0 + (sgn * w1) * q1)


@wp.func
def rot_two_columns(q: wp.quat) -> wp.spatial_vector:
    """The first two columns of q's rotation matrix, (col0, col1) as 6 floats: a continuous rotation encoding."""
    c0 = wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0))
    c1 = wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0))
    return wp.spatial_vector(c0[0], c0[1], c0[2], c1[0], c1[1], c1[2])
