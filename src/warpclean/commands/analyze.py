"""`warpclean analyze`: measure a clip's artifacts (penetration, ground, foot sliding, jitter) on device."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("analyze", help="measure penetration, ground contact, foot sliding and jitter of a clip",
                       description="Analyze a USD clip on device: self- and inter-character penetration per frame "
                                   "(and the worst pair), lowest point (ground penetration and floating), foot "
                                   "stances and skate, jitter, pops (frames where capture glitched: a body 25+ cm off "
                                   "its neighbours and back). Prints a table; optionally writes JSON and PNGs.")
    p.add_argument("clip", metavar="CLIP.usda", help="clip to analyze (warpclean's USD clip format)")
    p.add_argument("--json", metavar="REPORT.json", help="write the full report (summary and per-frame values)")
    p.add_argument("--plots", metavar="DIR", help="write penetration.png, root_height.png, feet.png into DIR")
    p.add_argument("--against", metavar="RAW.usda",
                   help="compare the clip's props with this clip's (a refined clip against its raw input): "
                        "trajectory error, landing point, foot contact near the recorded launch")
    p.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: Warp's default)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analysis.artifacts import analyze_file

    report = analyze_file(args.clip, json_path=args.json, plots_dir=args.plots, device=args.device, force=args.force,
                          against=args.against)
    print(report.table())
    for label, path in (("report", args.json), ("plots", args.plots)):
        if path:
            print(f"wrote {label}: {path}")
    return 0
