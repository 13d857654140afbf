"""`warpclean demo`: write the bundled demo clip (our own keyframes, artifacts on purpose); --duo: two characters."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("demo", help="write the demo clip (a keyframed step-and-reach with artifacts put in)",
                       description="Author the demo clip: a step-and-reach keyframed by warpclean itself, with the "
                                   "right hand driven into the chest, a floating root and a sliding stance foot. "
                                   "--duo: two walkers whose paths cross with their torsos overlapping, one pushing "
                                   "its hand into the other's chest (inter-character penetration on purpose).")
    p.add_argument("-o", "--output", required=True, help="output clip (.usda)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--duo", action="store_true", help="the two-character demo (crossing walkers)")
    p.add_argument("--clean", action="store_true", help="author the motion without the artifacts (--duo: the "
                                                        "walkers pass 0.9 m apart, no push)")
    p.add_argument("--kick", action="store_true", help="the kick demo: a kick and a ball whose recorded flight "
                                                       "starts with the foot 10 cm short of it (phantom contact)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..atomic import check_output_path
    from ..demos.step_reach import CleanDemoConfig, DemoConfig, make_demo_clip
    from ..io.usd_clip import save_clip

    check_output_path(args.output, args.force)
    if args.kick:
        from ..demos.kick import KickConfig, make_kick_clip

        clip = make_kick_clip(KickConfig(fps=args.fps))
        save_clip(clip, args.output, force=args.force)
        k = clip.meta["kick"]
        print(f"wrote {args.output}: {clip.frames} frames at {clip.fps:g} fps ({clip.duration:.1f} s), ball launched "
              f"at frame {k['launch_frame']} with the foot {k['foot_gap_m'] * 100:.0f} cm short of it")
        return 0
    if args.duo:
        from ..demos.duo import CleanDuoConfig, DuoConfig, make_duo_clip

        clip = make_duo_clip((CleanDuoConfig if args.clean else DuoConfig)(fps=args.fps))
        save_clip(clip, args.output, force=args.force)
        arts = ", ".join(k for k, v in clip.meta["artifacts"].items() if v.get("frames")) or "none"
        print(f"wrote {args.output}: {len(clip.characters)} characters, {clip.frames} frames at {clip.fps:g} fps "
              f"({clip.duration:.1f} s), inter-penetration on purpose: {arts}")
        return 0
    clip = make_demo_clip((CleanDemoConfig if args.clean else DemoConfig)(fps=args.fps))
    save_clip(clip, args.output, force=args.force)
    print(f"wrote {args.output}: {clip.frames} frames at {clip.fps:g} fps ({clip.duration:.1f} s), "
          f"artifacts: {', '.join(k for k, v in clip.meta['artifacts'].items() if v.get('frames'))}")
    return 0
