"""`warpclean report`: the before/after report of a cleanup (JSON, a self-contained HTML page, PNGs, a GIF)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("report", help="before/after report of a cleanup: JSON, HTML, plots and pictures",
                       description="Analyse the raw and the refined clip and write into DIR: report.json (both "
                                   "analyses and their differences), report.html (one self-contained page), "
                                   "root_height.png, penetration.png, feet.png, filmstrip.png and preview.gif.")
    p.add_argument("raw", metavar="RAW.usda", help="the clip before cleanup")
    p.add_argument("refined", metavar="REFINED.usda", help="the clip after cleanup")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder to write (created if missing)")
    p.add_argument("--no-pictures", action="store_true", help="leave out the filmstrip and the animated preview")
    p.add_argument("--device", default=None, help="Warp device for the analysis (default: Warp's default)")
    p.add_argument("--force", action="store_true", help="overwrite existing report files")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..review.report import report_files, table_rows

    report = report_files(args.raw, args.refined, args.output, force=args.force, device=args.device,
                          pictures=not args.no_pictures)
    rows = [("metric", "unit", "raw", "refined", "change")] + table_rows(report.differences)
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    for r in rows:
        print("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    print(f"wrote {report.out_dir}/: {', '.join(sorted(report.files))}")
    return 0
