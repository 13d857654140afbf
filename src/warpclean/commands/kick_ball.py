"""`warpclean kick-ball`: put a ball into a clip with a kick, a phantom contact on purpose
(`warpclean.edit.kicked_ball`)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("kick-ball", help="add a kicked ball to a clip with a kick (phantom contact on purpose)",
                       description="Write a copy of a clip with a ball that rests on the ground GAP short of the "
                                   "kicking foot at the strike frame and then flies off as that strike would "
                                   "launch it: by default as the simulator moves it when the clip's foot, moved "
                                   "forward to touch it, strikes it; with --flight impact by a normal impact "
                                   "along the foot's travel. The foot never touches it: what `warpclean clean` has "
                                   "to make real. The input is never modified.")
    p.add_argument("clip", metavar="CLIP.usda", help="input clip (warpclean's USD clip format)")
    p.add_argument("-o", "--output", required=True, metavar="KICK.usda", help="clip to write")
    p.add_argument("--foot", default="right_foot", help="the kicking foot's body (default right_foot)")
    p.add_argument("--character", default=None, help="the kicking character's name (default: the first)")
    p.add_argument("--frame", type=int, default=None,
                   help="strike frame, the ball's last at rest (default: of the frames where the foot rises "
                        "through the ball's height, the one whose strike sends the ball fastest, lifting it if any "
                        "does; with --flight impact, the foot's fastest frame below the ball's centre)")
    p.add_argument("--flight", choices=("simulated", "impact"), default="simulated",
                   help="how the recorded flight is made: the clip's foot striking the ball in the simulator "
                        "(default), or a normal impact along the foot's travel, ballistic then rolling")
    p.add_argument("--gap", type=float, default=0.10, metavar="M", help="foot-to-ball gap at the strike (0.10 m)")
    p.add_argument("--loft-deg", type=float, default=None,
                   help="impact flight: launch angle above the horizontal, deg (default: the foot's direction of "
                        "travel)")
    p.add_argument("--strike-restitution", type=float, default=None, metavar="E",
                   help="impact flight: restitution the launch speed is computed with (default e^-2 = 0.135, "
                        "what the simulator's contact gives; the ball's own 0.6 is written to the prop but not "
                        "simulated)")
    p.add_argument("--radius", type=float, default=0.11, metavar="M", help="ball radius (0.11 m, a football)")
    p.add_argument("--mass", type=float, default=0.43, metavar="KG", help="ball mass (0.43 kg)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..atomic import check_output_path
    from ..errors import InputError
    from ..io.usd_clip import load_clip, save_clip
    from ..edit.kicked_ball import KickedBallCfg, add_kicked_ball

    check_output_path(args.output, args.force)
    clip = load_clip(args.clip)
    names = [c.name for c in clip.characters]
    if args.character is not None and args.character not in names:
        raise InputError(args.clip, f"no character {args.character!r} (characters: {', '.join(names)})")
    index = 0 if args.character is None else names.index(args.character)
    strike = {} if args.strike_restitution is None else {"strike_restitution": args.strike_restitution}
    if args.flight == "simulated" and (args.loft_deg is not None or args.strike_restitution is not None):
        raise InputError(args.clip, "--loft-deg and --strike-restitution are for --flight impact: the simulated "
                                    "strike gives its own")
    cfg = KickedBallCfg(foot=args.foot, strike_frame=args.frame, gap_m=args.gap, loft_deg=args.loft_deg,
                        radius=args.radius, mass=args.mass, flight=args.flight, **strike)
    out = add_kicked_ball(clip, cfg, character=index, source=str(args.clip))
    save_clip(out, args.output, force=args.force)
    k = out.meta["kick"]
    v = k["launch_velocity_m_s"]
    speed = sum(x * x for x in v) ** 0.5
    pushed = (f" (the follow-through pushes it on to {k['peak_speed_m_s']:.2f})"
              if k["peak_speed_m_s"] > 1.05 * speed else "")
    flight = (f"touching down at frame {k['landing_frame']}" if k["airborne"] else
              "rolling along the ground (no flight: the foot moves level or down, or meets the ball above its "
              "equator)")
    print(f"wrote {args.output}: ball struck by {k['character']}'s {k['foot']} at frame {k['launch_frame']} "
          f"(foot {k['foot_gap_m'] * 100:.0f} cm short of it), launched at {speed:.2f} m/s{pushed}, "
          f"{flight}")
    return 0
