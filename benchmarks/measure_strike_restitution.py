"""The restitution SolverMuJoCo's contact gives a kick: the humanoid's foot box, with the striking leg's mass and no
gravity, flies head-on into the football at rest at 1-8 m/s (the training scene's solver, contact settings and
rate); e = (v_ball - v_foot after) / v_foot before. `warpclean.edit.kicked_ball` launches its records at e^-2 = 0.135.

    python benchmarks/measure_strike_restitution.py --out benchmarks/results/strike_restitution.json
"""

from __future__ import annotations

import argparse
import json

import newton
import numpy as np
import warp as wp

from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.clip import Prop
from warpclean.env.config import SimCfg
from warpclean.env.scene import add_prop_body, build_solver, set_contact_gap
from warpclean.edit.kicked_ball import KickedBallCfg


def strike(speed: float, striking_mass: float, cfg: SimCfg, ball_cfg: KickedBallCfg) -> tuple[float, float]:
    """(ball, foot) velocity along the strike 0.1 s after a head-on strike at `speed`."""
    ball = Prop("Ball", ball_cfg.radius, ball_cfg.mass, np.zeros((1, 3)), quat.identity((1,)), ball_cfg.friction,
                ball_cfg.restitution)
    (shape,) = HUMANOID.bodies[HUMANOID.body_index("right_foot")].shapes
    half = [float(h) for h in shape.half_extents]
    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    builder.default_shape_cfg.mu = cfg.friction
    set_contact_gap(builder, cfg.contact_gap)
    _, bc, bd = add_prop_body(builder, ball)
    foot = builder.add_body(xform=wp.transform(wp.vec3(-0.5, 0.0, 0.11), wp.quat_identity()), label="striker")
    density = float(striking_mass / (8 * np.prod(half)))
    builder.add_shape_box(foot, hx=half[0], hy=half[1], hz=half[2],
                          cfg=newton.ModelBuilder.ShapeConfig(density=density, mu=cfg.friction))
    j = builder.joint_count - 1
    fq, fd = builder.joint_q_start[j], builder.joint_qd_start[j]
    model = builder.finalize(device="cpu")
    model.set_gravity((0.0, 0.0, 0.0))
    solver = build_solver(model, cfg, mujoco_c=True)
    s0, s1, control = model.state(), model.state(), model.control()
    q, qd = s0.joint_q.numpy(), s0.joint_qd.numpy()
    q[bc:bc + 3] = (0.0, 0.0, ball_cfg.radius)
    q[fq:fq + 3] = (-ball_cfg.radius - half[0] - 0.005, 0.0, ball_cfg.radius)
    qd[fd] = speed
    s0.joint_q.assign(q)
    s0.joint_qd.assign(qd)
    newton.eval_fk(model, s0.joint_q, s0.joint_qd, s0)
    for _ in range(int(0.1 / cfg.physics_dt)):
        s0.clear_forces()
        solver.step(s0, s1, control, None, cfg.physics_dt)
        s0, s1 = s1, s0
    qd = s0.joint_qd.numpy()
    return float(qd[bd]), float(qd[fd])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--striking-mass", type=float, default=4.119, help="kg (the humanoid's foot and shin)")
    args = ap.parse_args()
    cfg, ball_cfg = SimCfg(), KickedBallCfg()
    rows = []
    for speed in (1.0, 2.0, 4.0, 6.0, 8.0):
        v_ball, v_foot = strike(speed, args.striking_mass, cfg, ball_cfg)
        rows.append({"foot_m_s": speed, "ball_m_s": round(v_ball, 4), "foot_after_m_s": round(v_foot, 4),
                     "restitution": round((v_ball - v_foot) / speed, 4), "ball_over_foot": round(v_ball / speed, 4)})
        print(rows[-1])
    with open(args.out, "w") as f:
        json.dump({"striking_mass_kg": args.striking_mass, "ball_mass_kg": ball_cfg.mass,
                   "record_restitution": ball_cfg.strike_restitution, "strikes": rows}, f, indent=1)


if __name__ == "__main__":
    main()
