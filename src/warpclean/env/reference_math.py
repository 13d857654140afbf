"""Host-side (float64 NumPy) maths that turns a clip into the reference arrays the tracking env reads.

- `joint_coords` / `coord_velocities`: per-frame joint coordinates [T, Q] in `JointLayout` order (spherical joints
  as intrinsic XYZ Euler angles, kept on a continuous branch; revolute joints as the angle about the axis, unwrapped)
  and their time derivatives, which is what Newton's D6/revolute `joint_qd` holds (Euler-angle rates).
- `body_velocities`: body linear and angular velocities [T, B, 3] by central finite differences.
- `reference_arrays`: all of it for one character, with linear velocities taken at the bodies' centres of mass
  (Newton's `body_qd` and FREE-joint `joint_qd` convention).

Z up, metres, seconds, radians; quaternions x y z w.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .. import quat
from ..character import Character
from ..clip import CharacterMotion
from ..kinematics import body_transforms
from .layout import KIND_SPHERICAL, JointLayout

_GIMBAL_COS = 1e-9  # float64: below this |cos b| the X and Z angles are not separable


def _wrap(x: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return x - 2.0 * np.pi * np.floor((x + np.pi) / (2.0 * np.pi))


def euler_xyz_near(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Intrinsic XYZ Euler angles [..., 3] of quaternions q [..., 4] nearest ref [..., 3].

    Of the two solutions (a, b, c) and (a + pi, pi - b, c + pi), each angle taken as its 2 pi-equivalent nearest
    ref's, the one nearer ref (squared distance); at gimbal lock (b = +-pi/2, only a + c or c - a defined) the split
    nearest ref. The float64 twin of `warpclean.kernels.rotations.quat_to_euler_xyz_near`.
    """
    r = quat.to_matrix(q)
    ref = np.broadcast_to(np.asarray(ref, np.float64), r.shape[:-2] + (3,))
    ra, rb, rc = ref[..., 0], ref[..., 1], ref[..., 2]
    cos_b = np.hypot(r[..., 0, 0], r[..., 0, 1])
    a0 = np.arctan2(-r[..., 1, 2], r[..., 2, 2])
    b0 = np.arctan2(r[..., 0, 2], cos_b)
    c0 = np.arctan2(-r[..., 0, 1], r[..., 0, 0])
    near = lambda x, y: y + _wrap(x - y)  # noqa: E731
    e1 = np.stack([near(a0, ra), near(b0, rb), near(c0, rc)], -1)
    e2 = np.stack([near(a0 + np.pi, ra), near(np.pi - b0, rb), near(c0 + np.pi, rc)], -1)
    out = np.where((np.sum((e2 - ref) ** 2, -1) < np.sum((e1 - ref) ** 2, -1))[..., None], e2, e1)
    lock = cos_b < _GIMBAL_COS
    if lock.any():
        s = np.arctan2(r[..., 1, 0], r[..., 1, 1])
        up = r[..., 0, 2] > 0
        b = near(np.where(up, 0.5 * np.pi, -0.5 * np.pi), rb)
        d = np.where(up, _wrap(s - (ra + rc)), _wrap(s - (rc - ra)))
        g = np.stack([np.where(up, ra + 0.5 * d, ra - 0.5 * d), b, rc + 0.5 * d], -1)
        out = np.where(lock[..., None], g, out)
    return out


def joint_coords(motion: CharacterMotion, layout: JointLayout) -> np.ndarray:
    """Joint coordinates [T, Q] of every frame, continuous in time.

    Frame 0 takes the Euler solution nearest the rest pose (all zeros), each later frame the one nearest the frame
    before: no 2 pi jumps and no branch flips when a hip flexes past 90 degrees.
    """
    t = motion.frames
    out = np.zeros((t, layout.num_coords))
    rot = quat.normalize(motion.joint_rot_b)
    spherical = [j for j in range(layout.num_joints) if layout.joint_kind[j] == KIND_SPHERICAL]
    if spherical:  # frame by frame (each nearest the one before), all spherical joints at once
        bodies = [layout.joint_body[j] for j in spherical]
        cols = np.concatenate([np.arange(layout.coord_start[j], layout.coord_start[j] + 3) for j in spherical])
        prev = np.zeros((len(spherical), 3))
        for f in range(t):
            prev = euler_xyz_near(rot[f, bodies], prev)
            out[f, cols] = prev.reshape(-1)
    for j in range(layout.num_joints):
        b, s = layout.joint_body[j], layout.coord_start[j]
        if layout.joint_kind[j] != KIND_SPHERICAL:
            # twist angle about the axis (the joint's rotation is about it, up to capture noise)
            axis = layout.axis[j] / np.linalg.norm(layout.axis[j])
            angle = 2.0 * np.arctan2(rot[:, b, :3] @ axis, rot[:, b, 3])
            out[:, s] = np.unwrap(_wrap(angle))
    return out


def coord_velocities(coords: np.ndarray, fps: float) -> np.ndarray:
    """Time derivative [T, Q] of continuous coordinates (central differences, one-sided at the ends), rad/s."""
    if coords.shape[0] < 2:
        return np.zeros_like(coords)
    return np.gradient(coords, 1.0 / fps, axis=0)


def body_velocities(pos: np.ndarray, rot: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear [T, B, 3] (m/s) and angular [T, B, 3] (rad/s, world frame) velocities of world poses pos, rot [T, B].

    Central differences inside, one-sided at the ends; the angular velocity of q_{t-1} -> q_{t+1} is
    log(q_{t+1} q_{t-1}^-1) / (2 dt), exact for a constant-rate rotation.
    """
    t = pos.shape[0]
    if t < 2:
        return np.zeros_like(pos), np.zeros_like(pos)
    lin = np.gradient(pos, 1.0 / fps, axis=0)
    q = quat.continuous(quat.normalize(rot), axis=0)
    ang = np.empty_like(pos)
    ang[1:-1] = quat.to_rotvec(quat.mul(q[2:], quat.conj(q[:-2]))) * (0.5 * fps)
    ang[0] = quat.to_rotvec(quat.mul(q[1], quat.conj(q[0]))) * fps
    ang[-1] = quat.to_rotvec(quat.mul(q[-1], quat.conj(q[-2]))) * fps
    return lin, ang


def body_com_offsets(character: Character) -> np.ndarray:
    """Centre of mass of each body in its own frame [B, 3], m: the mass-weighted centres of its shapes (spheres,
    capsules and boxes are symmetric about their centres), as Newton computes it from the same shapes."""
    com = np.zeros((character.body_count, 3))
    for i, b in enumerate(character.bodies):
        mass = np.array([s.mass for s in b.shapes])
        if mass.sum() <= 0:
            continue
        centres = np.array([np.asarray(s.p0) if s.p1 is None else 0.5 * (np.asarray(s.p0) + np.asarray(s.p1))
                            for s in b.shapes])
        com[i] = (mass[:, None] * centres).sum(0) / mass.sum()
    return com


@dataclass
class ReferenceArrays:
    """One character's reference at one rate, all float64, F frames.

    root_pos_w [F, 3], root_rot_w [F, 4]; root_lin_vel_w [F, 3] (of the root's centre of mass, world) and
    root_ang_vel_w [F, 3] (world): the root's Newton FREE-joint qd. q, qd [F, Q]: joint coordinates and their rates.
    body_pos_w [F, B, 3] (body origins), body_rot_w [F, B, 4]; body_lin_vel_w [F, B, 3] (at each body's centre of
    mass, as Newton's body_qd), body_ang_vel_w [F, B, 3] (world).
    """

    fps: float
    root_pos_w: np.ndarray
    root_rot_w: np.ndarray
    root_lin_vel_w: np.ndarray
    root_ang_vel_w: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    body_pos_w: np.ndarray
    body_rot_w: np.ndarray
    body_lin_vel_w: np.ndarray
    body_ang_vel_w: np.ndarray

    @property
    def frames(self) -> int:
        return int(self.root_pos_w.shape[0])


def reference_arrays(motion: CharacterMotion, fps: float, layout: JointLayout | None = None,
                     at_com: bool = True) -> ReferenceArrays:
    """Reference arrays of `motion` sampled at `fps` (resample the clip first for another rate).

    at_com: linear velocities of the bodies' centres of mass (Newton's convention) rather than of their origins.
    """
    layout = layout or JointLayout.from_character(motion.character)
    pos, rot = body_transforms(motion, "cpu")
    pos[:, 0], rot[:, 0] = motion.root_pos_w, quat.normalize(motion.root_rot_w)  # keep the root exact (FK is f32)
    rot = quat.continuous(rot, axis=0)
    com_b = body_com_offsets(motion.character) if at_com else np.zeros((motion.character.body_count, 3))
    lin, ang = body_velocities(pos + quat.rotate(rot, com_b), rot, fps)
    q = joint_coords(motion, layout)
    return ReferenceArrays(fps, pos[:, 0].copy(), rot[:, 0].copy(), lin[:, 0].copy(), ang[:, 0].copy(), q,
                           coord_velocities(q, fps), pos, rot, lin, ang)


def stack_references(refs: list[ReferenceArrays]) -> ReferenceArrays:
    """M references of F frames each stacked along the frame axis (row m * F + f), as the kernels take them."""
    if len({r.frames for r in refs}) != 1 or len({r.fps for r in refs}) != 1:
        raise ValueError("references to stack need the same frame count and rate")
    parts = {f.name: np.concatenate([getattr(r, f.name) for r in refs], axis=0) for f in fields(ReferenceArrays)
             if f.name != "fps"}
    return ReferenceArrays(refs[0].fps, **parts)
