"""A kicked ball's recorded flight, simulated: the clip's own kicking foot strikes the ball in the training solver.

Why simulate and not derive the flight from the foot's velocity (`kicked_ball.launch_velocity`): where the foot meets
the ball decides where the ball goes. A foot rising through the ball's height meets a ball on the ground above its
equator and drives it along the ground, whatever the foot's direction of travel: the shared DeepMimic kick's foot
rises 7 cm a frame, and a record launched along its travel (22 deg up) asked for a loft that the clip's strike does
not make (landing 58-70 cm off after training, benchmarks/RESULTS.md). Here the flight is what SolverMuJoCo does with
the clip's strike, so the record is one that the policy's physics can give.

The striker: the kicking foot's shapes on one free body with the striking leg's mass (foot and shin, as in
`kicked_ball`), moved forward along the strike's direction by `shift` (the phantom gap: the capture's foot stops
short of the ball; the striker is where the foot had to be to touch it). At every frame of the strike window it is
put back on the clip's path (position, rotation, and the velocity to the next frame); between frames it moves freely
with gravity cancelled, so the ball's push slows it as it would slow the leg. After the window it is parked far
away: the record is of one strike and its follow-through (4 frames by default, 0.13 s at 30 fps: a foot kept on
its path catches a ball that the ground's friction has slowed to rolling and pushes it again, as the DeepMimic kick's
accelerating foot does for three frames), not of the foot coming back down. Ground, ball and contact settings are the
training scene's (`SimCfg`), at its physics rate.
"""

from __future__ import annotations

import math

import newton
import numpy as np
import warp as wp

from .. import quat
from ..character import Shape
from ..clip import Prop
from ..env.config import SimCfg
from ..env.scene import add_prop_body, build_solver, set_contact_gap

PARKED_M = (0.0, 0.0, 100.0)
"""Where the striker waits outside its strike window: far above anything it could touch."""


def _add_striker(builder: newton.ModelBuilder, shapes: list[Shape], mass: float, friction: float) -> int:
    """One free body carrying `shapes` (a body's, in its frame) with total mass `mass` (uniform density)."""
    cfg = newton.ModelBuilder.ShapeConfig(density=float(mass / sum(s.volume for s in shapes)), mu=friction)
    body = builder.add_body(xform=wp.transform(wp.vec3(*PARKED_M), wp.quat_identity()), label="striker")
    for s in shapes:
        centre = np.asarray(s.p0, float) if s.p1 is None else 0.5 * (np.asarray(s.p0, float) + np.asarray(s.p1, float))
        if s.kind == "box":
            hx, hy, hz = (float(h) for h in s.half_extents)
            builder.add_shape_box(body, xform=wp.transform(wp.vec3(*centre), wp.quat_identity()), hx=hx, hy=hy,
                                  hz=hz, cfg=cfg)
        elif s.kind == "sphere":
            builder.add_shape_sphere(body, xform=wp.transform(wp.vec3(*centre), wp.quat_identity()),
                                     radius=float(s.radius), cfg=cfg)
        else:  # Newton's capsule lies along its Z: turn Z onto the segment
            axis = np.subtract(s.p1, s.p0)
            length = float(np.linalg.norm(axis))
            z = np.array([0.0, 0.0, 1.0])
            turn = np.cross(z, axis / length)
            angle = math.atan2(float(np.linalg.norm(turn)), float(np.dot(z, axis / length)))
            q = quat.from_axis_angle(turn if np.linalg.norm(turn) > 1e-12 else np.array([1.0, 0.0, 0.0]), angle)
            builder.add_shape_capsule(body, xform=wp.transform(wp.vec3(*centre), wp.quat(*(float(x) for x in q))),
                                      radius=float(s.radius), half_height=0.5 * length, cfg=cfg)
    return body


def path_pose(pos: np.ndarray, rot: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """A body's pose at fractional frame `t` of its path (positions [T, 3] lerped, rotations [T, 4] nlerped)."""
    i = int(min(max(math.floor(t), 0), pos.shape[0] - 2))
    a = t - i
    q1 = rot[i + 1] * (1.0 if np.dot(rot[i], rot[i + 1]) >= 0.0 else -1.0)
    q = quat.normalize(rot[i] * (1.0 - a) + q1 * a)
    return pos[i] * (1.0 - a) + pos[i + 1] * a, q


def simulate_strike(shapes: list[Shape], striking_mass: float, pos: np.ndarray, rot: np.ndarray, strike: int,
                    shift: np.ndarray, ball: Prop, rest: np.ndarray, fps: float, window: int = 4,
                    cfg: SimCfg | None = None, frames: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ball's centres [T, 3] and rotations [T, 4] (x y z w) when the kicking body (its `shapes`, its path
    `pos` [T, 3], `rot` [T, 4] at `fps`, moved by `shift` [3]) strikes it at rest at `rest` from frame `strike` for
    `window` frames (see the module). T = `frames` (default: the path's); frames up to `strike` are at rest."""
    cfg = cfg or SimCfg()
    frames = pos.shape[0] if frames is None else frames
    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    builder.default_shape_cfg.mu = cfg.friction
    set_contact_gap(builder, cfg.contact_gap)
    _, ball_q, ball_qd = add_prop_body(builder, ball)
    striker = _add_striker(builder, shapes, striking_mass, cfg.friction)
    j = builder.joint_count - 1
    striker_q, striker_qd = builder.joint_q_start[j], builder.joint_qd_start[j]
    builder.add_ground_plane()
    model = builder.finalize(device="cpu")
    solver = build_solver(model, cfg, mujoco_c=True)
    s0, s1, control = model.state(), model.state(), model.control()
    com_local = model.body_com.numpy()[striker].astype(float)
    substeps = max(1, int(round(1.0 / (fps * cfg.physics_dt))))
    dt = 1.0 / (fps * substeps)
    lift = np.zeros((model.body_count, 6), np.float32)  # body_f is (force, torque): hold the striker up
    lift[striker, 2] = striking_mass * float(-model.gravity.numpy()[0][2])

    q = s0.joint_q.numpy()
    q[ball_q:ball_q + 3] = rest
    s0.joint_q.assign(q)
    centres = np.repeat(np.asarray(rest, float)[None], frames, axis=0)
    rotations = quat.identity((frames,))
    for f in range(strike, frames - 1):
        q, qd = s0.joint_q.numpy(), s0.joint_qd.numpy()
        if f < min(strike + window, pos.shape[0] - 1):  # back on the clip's path, with its velocity to the next frame
            p0, r0 = path_pose(pos, rot, f)
            p1, r1 = path_pose(pos, rot, f + 1)
            q[striker_q:striker_q + 3] = p0 + shift
            q[striker_q + 3:striker_q + 7] = r0
            qd[striker_qd:striker_qd + 3] = (p1 + quat.rotate(r1, com_local) - p0 - quat.rotate(r0, com_local)) * fps
            qd[striker_qd + 3:striker_qd + 6] = quat.to_rotvec(quat.mul(r1, quat.conj(r0))) * fps
        else:
            q[striker_q:striker_q + 3] = PARKED_M
            qd[striker_qd:striker_qd + 6] = 0.0
        s0.joint_q.assign(q)
        s0.joint_qd.assign(qd)
        newton.eval_fk(model, s0.joint_q, s0.joint_qd, s0)
        for _ in range(substeps):
            s0.body_f.assign(lift)  # the only applied force, so it also clears the last step's
            solver.step(s0, s1, control, None, dt)
            s0, s1 = s1, s0
        q = s0.joint_q.numpy()
        centres[f + 1] = q[ball_q:ball_q + 3]
        rotations[f + 1] = q[ball_q + 3:ball_q + 7]
    return centres, rotations
