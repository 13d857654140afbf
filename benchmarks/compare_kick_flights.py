"""The two ways `warpclean kick-ball` makes a ball's recorded flight, side by side: the impact model (launched along
the foot's travel) and the simulated strike (the clip's foot, moved by the gap, striking the ball in the training
solver), on the kick demo and the shared DeepMimic kick; and the simulated strike head-on, the strike alone against
its follow-through.

    python benchmarks/compare_kick_flights.py --out benchmarks/results/kick_flights.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from warpclean import quat
from warpclean.character import HUMANOID
from warpclean.clip import Prop
from warpclean.demos.kick import make_kick_clip
from warpclean.io.deepmimic import load_deepmimic
from warpclean.edit.kicked_ball import KickedBallCfg, add_kicked_ball, launch_velocity
from warpclean.edit.strike_sim import simulate_strike

SHARED = Path(__file__).resolve().parents[2] / "shared"
DEEPMIMIC_KICK = SHARED / "data" / "motions" / "deepmimic" / "humanoid3d_kick.txt"


def describe(clip) -> dict:
    k, ball = clip.meta["kick"], clip.props[-1].pos_w
    v = np.asarray(k["launch_velocity_m_s"])
    rest = np.asarray(k["ball_rest_m"])
    return {"flight": k["flight"], "strike_frame": k["launch_frame"], "airborne": k["airborne"],
            "launch_m_s": round(float(np.linalg.norm(v)), 3),
            "launch_deg": round(float(np.degrees(np.arctan2(v[2], np.linalg.norm(v[:2])))), 1),
            "peak_m_s": k.get("peak_speed_m_s"), "apex_m": round(float(ball[:, 2].max()), 3),
            "landing_frame": k["landing_frame"],
            "landing_from_rest_m": round(float(np.linalg.norm(np.subtract(k["landing_point_m"], rest)[:2])), 3),
            "end_from_rest_m": round(float(np.linalg.norm((ball[-1] - rest)[:2])), 3)}


def head_on(speed: float, window: int, mass: float, cfg: KickedBallCfg, fps: float = 30.0) -> float:
    """Peak ball speed over foot speed: the foot's box at ball-centre height, touching the ball at frame 5."""
    (shape,) = HUMANOID.bodies[HUMANOID.body_index("right_foot")].shapes
    frames, strike = 16, 5
    t = (np.arange(frames) - strike) / fps
    front = np.asarray(shape.p0)[0] + shape.half_extents[0]
    pos = np.stack([speed * t - front, np.full(frames, -shape.p0[1]), np.full(frames, cfg.radius - shape.p0[2])],
                   axis=1)
    rest = np.array([cfg.radius, 0.0, cfg.radius])
    ball = Prop("Ball", cfg.radius, cfg.mass, rest[None], quat.identity((1,)), cfg.friction, cfg.restitution)
    centres, _ = simulate_strike([shape], mass, pos, quat.identity((frames,)), strike, np.zeros(3), ball, rest, fps,
                                 window=window)
    return float(np.max(np.linalg.norm(np.diff(centres, axis=0), axis=1)) * fps / speed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    out = {"clips": {}, "head_on": []}
    demo = make_kick_clip()
    bare = demo.copy()
    bare.props, bare.meta = [], {}
    clips = {"kick_demo": (bare, demo.meta["kick"]["launch_frame"])}
    if DEEPMIMIC_KICK.exists():
        clips["deepmimic_kick"] = (load_deepmimic(DEEPMIMIC_KICK), None)
    for name, (clip, frame) in clips.items():
        rows = {"demo_record": describe(demo)} if name == "kick_demo" else {}
        rows["impact"] = describe(add_kicked_ball(clip, KickedBallCfg(flight="impact", strike_frame=frame)))
        rows["simulated_same_frame"] = describe(add_kicked_ball(clip, KickedBallCfg(
            strike_frame=rows["impact"]["strike_frame"])))
        rows["simulated"] = describe(add_kicked_ball(clip, KickedBallCfg()))
        out["clips"][name] = rows
        for k, v in rows.items():
            print(name, k, v)
    cfg, mass = KickedBallCfg(), 4.119
    for speed in (1.0, 3.0, 6.0):
        impact = launch_velocity(np.array([speed, 0.0, 0.0]), mass, cfg)[0] / speed
        row = {"foot_m_s": speed, "impact_model": round(float(impact), 3),
               "strike_alone": round(head_on(speed, 1, mass, cfg), 3),
               "with_follow_through": round(head_on(speed, 4, mass, cfg), 3)}
        out["head_on"].append(row)
        print(row)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
