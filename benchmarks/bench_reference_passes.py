"""The reference passes a cleanup can run before training, on the suite's inputs, kinematically (no training).

Stance hold (`warpclean.edit.stance_hold`, `CleanConfig.hold_stance_feet`): how far it moves each input's root back
towards the clean clip's path, and how far it moves the clean clip itself (the drift a capture has of its own):
global MPJPE to the clean clip of the input, the held input and the held clean clip, and each one's skate on the
clean clip's stances.

Reference low-pass (`warpclean.edit.smoothing`, `CleanConfig.smooth_reference_s`) at each `--widths` FWHM: jitter of the
low-passed input and of the low-passed clean clip over the clean clip's, and their root-relative MPJPE to it.

Arm depenetration (`warpclean.edit.depenetrate`, `CleanConfig.depenetrate_arms`), after the 0.1-s low-pass as
clean() runs it: root-relative MPJPE to the clean clip of the input and the depenetrated input (each also low-passed
first), how far it moves the clean clip itself, the arms' self-penetration before and after, and the jitter it adds.

Foot lock (`warpclean.edit.foot_lock`, `CleanConfig.lock_feet`), after the low-pass and the stance hold as clean()
runs them: skate on the clean clip's stances before and after it, how far it moves the pose (root-relative MPJPE to
the clean clip) and the clean clip itself, and its jitter.

The reference each training config tracks (`--configs`: the defaults and benchmarks/configs/ppo_NAME.toml, made by
`train.reference_passes` as clean() makes it): its root-relative MPJPE to the clean clip, self-penetration, skate on
the clean clip's stances and jitter: what a policy that tracked it exactly would give.

Training figures with either pass come from bench_suite.py --config benchmarks/configs/ppo_stance_hold.toml /
ppo_smooth_reference.toml.

    PYTHONPATH=src python benchmarks/bench_reference_passes.py [--runs walk_drift,...] [--widths 0.05,0.1]
        [--configs reference_passes,passes_depenetrate,passes_lock] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))


def one_run(run, widths: list[float], configs: dict) -> dict:
    import bench_suite as bs
    from warpclean.analysis.artifacts import analyze
    from warpclean.analysis.mpjpe import clip_mpjpe
    from warpclean.edit.depenetrate import depenetrate_arms
    from warpclean.edit.foot_lock import lock_feet
    from warpclean.edit.smoothing import smooth_clip
    from warpclean.edit.stance_hold import hold_stance_feet
    from warpclean.train.reference_passes import reference_clip

    clean, given = bs.suite_input(run)
    reports = {}  # id(clip) -> (clip, its analysis): every clip here is analysed once

    def report(c):
        if id(c) not in reports:
            reports[id(c)] = (c, analyze(c, "cpu"))
        return reports[id(c)][1]

    def rr_cm(c) -> float:
        return round(clip_mpjpe(c, clean, "cpu")["root_relative_m"] * 100, 2)

    clean_report = report(clean)
    stances = clean_report.foot_skate_frames
    held, summary = hold_stance_feet(given)
    held_clean, summary_clean = hold_stance_feet(clean)
    clips = {"clean": clean, "input": given, "held_input": held, "held_clean": held_clean}
    row = {"run": run.name, "artifacts": run.artifacts,
           "stance_hold": {
               "global_mpjpe_cm": {k: round(clip_mpjpe(c, clean, "cpu")["global_m"] * 100, 2)
                                   for k, c in clips.items() if k != "clean"},
               "skate_on_clean_stances_m_s": {k: round(bs.skate_on(report(c), stances) or 0.0, 4)
                                              for k, c in clips.items()},
               "offset_max_m": {"input": summary["offset_max_m"][0], "clean": summary_clean["offset_max_m"][0]}},
           "smoothing": {}}
    jitter_clean = clean_report.summary.jitter_m_s2
    smoothed = {}  # (which, width) -> the low-passed clip
    for w in [0.0] + widths:
        entry = {}
        for name, c in (("input", given), ("clean", clean)):
            s = smoothed[name, w] = smooth_clip(c, w)
            entry[f"jitter_x_clean_{name}"] = round(report(s).summary.jitter_m_s2 / jitter_clean, 3)
            entry[f"mpjpe_rr_cm_{name}"] = rr_cm(s)
        row["smoothing"][f"{w:g}"] = entry
    low = smoothed.get(("input", 0.1)) or smooth_clip(given, 0.1)  # the width clean() is configured with
    turned = {"input": given, "smoothed_input": low, "turned_input": depenetrate_arms(given)[0],
              "turned_smoothed_input": depenetrate_arms(low)[0], "turned_clean": depenetrate_arms(clean)[0]}
    row["depenetration"] = {
        "mpjpe_rr_cm": {k: rr_cm(c) for k, c in turned.items()},
        "self_penetration_max_cm": {k: round(report(c).summary.self_penetration_max_m * 100, 2)
                                    for k, c in turned.items()},
        "jitter_x_clean": {k: round(report(c).summary.jitter_m_s2 / jitter_clean, 3) for k, c in turned.items()}}
    passed = hold_stance_feet(low)[0]
    locked = {"passed": passed, "locked": lock_feet(passed)[0], "locked_clean": lock_feet(clean)[0]}
    row["foot_lock"] = {
        "skate_on_clean_stances_m_s": {"clean": round(bs.skate_on(clean_report, stances) or 0.0, 4),
                                       **{k: round(bs.skate_on(report(c), stances) or 0.0, 4)
                                          for k, c in locked.items()}},
        "mpjpe_rr_cm": {k: rr_cm(c) for k, c in locked.items()},
        "jitter_x_clean": {k: round(report(c).summary.jitter_m_s2 / jitter_clean, 3)
                           for k, c in locked.items() if k != "locked_clean"}}
    row["configs"] = {}
    for name, cfg in configs.items():
        target, _ = reference_clip(given, report(given), cfg, "cpu")
        r = report(target)
        row["configs"][name] = {"mpjpe_rr_cm": rr_cm(target),
                                "self_penetration_max_cm": round(r.summary.self_penetration_max_m * 100, 2),
                                "skate_on_clean_stances_m_s": round(bs.skate_on(r, stances) or 0.0, 4),
                                "jitter_x_clean": round(r.summary.jitter_m_s2 / jitter_clean, 3)}
    return row


def markdown(rows: list[dict], widths: list[float]) -> str:
    lines = ["Stance hold:", "", "| run | global MPJPE to clean, cm: input / held input / held clean | skate on the "
             "clean stances, m/s: clean / input / held input / held clean | root moved, m: input / clean |",
             "|---|---|---|---|"]
    for r in rows:
        h = r["stance_hold"]
        g, s, o = h["global_mpjpe_cm"], h["skate_on_clean_stances_m_s"], h["offset_max_m"]
        lines.append(f"| {r['run']} | {g['input']:.1f} / {g['held_input']:.1f} / {g['held_clean']:.1f} | "
                     f"{s['clean']:.3f} / {s['input']:.3f} / {s['held_input']:.3f} / {s['held_clean']:.3f} | "
                     f"{o['input']:.2f} / {o['clean']:.2f} |")
    keys = [f"{w:g}" for w in [0.0] + widths]
    lines += ["", "Reference low-pass (FWHM s): jitter over the clean clip's, input / clean clip, and root-relative "
              "MPJPE to the clean clip, cm, input / clean clip:", "",
              "| run | " + " | ".join(f"{k} s" for k in keys) + " |", "|---|" + "---|" * len(keys)]
    for r in rows:
        cells = [f"{e['jitter_x_clean_input']:.2f}x / {e['jitter_x_clean_clean']:.2f}x, {e['mpjpe_rr_cm_input']:.1f}"
                 f" / {e['mpjpe_rr_cm_clean']:.1f}" for e in (r["smoothing"][k] for k in keys)]
        lines.append(f"| {r['run']} | " + " | ".join(cells) + " |")
    lines += ["", "Arm depenetration, after the 0.1-s low-pass (as clean() runs them): root-relative MPJPE to the "
              "clean clip, cm, input / low-passed / low-passed and turned (turned alone); the clean clip turned; "
              "self-penetration max, cm, input / low-passed and turned; jitter over the clean clip's, low-passed / "
              "low-passed and turned:", "",
              "| run | MPJPE rr cm | clean clip moved cm | self-pen cm | jitter x clean |", "|---|---|---|---|---|"]
    for r in rows:
        m, pen, jit = (r["depenetration"][k] for k in ("mpjpe_rr_cm", "self_penetration_max_cm", "jitter_x_clean"))
        lines.append(f"| {r['run']} | {m['input']:.2f} / {m['smoothed_input']:.2f} / {m['turned_smoothed_input']:.2f}"
                     f" ({m['turned_input']:.2f}) | {m['turned_clean']:.2f} | {pen['input']:.2f} / "
                     f"{pen['turned_smoothed_input']:.2f} | {jit['smoothed_input']:.2f} / "
                     f"{jit['turned_smoothed_input']:.2f} |")
    lines += ["", "Foot lock, after the low-pass and the stance hold (as clean() runs them): skate on the clean clip's "
              "stances, m/s, clean / passed / passed and locked / the clean clip locked; root-relative MPJPE to the "
              "clean clip, cm, passed / locked / the clean clip locked; jitter over the clean clip's, passed / "
              "locked:", "", "| run | skate on clean stances m/s | MPJPE rr cm | jitter x clean |", "|---|---|---|---|"]
    for r in rows:
        k, m, j = (r["foot_lock"][x] for x in ("skate_on_clean_stances_m_s", "mpjpe_rr_cm", "jitter_x_clean"))
        lines.append(f"| {r['run']} | {k['clean']:.3f} / {k['passed']:.3f} / {k['locked']:.3f} / "
                     f"{k['locked_clean']:.3f} | {m['passed']:.2f} / {m['locked']:.2f} / {m['locked_clean']:.2f} | "
                     f"{j['passed']:.2f} / {j['locked']:.2f} |")
    names = list(rows[0]["configs"]) if rows else []
    lines += ["", "The reference each config trains on: root-relative MPJPE to the clean clip cm / self-penetration "
              "cm / skate on the clean clip's stances m/s / jitter over the clean clip's:", "",
              "| run | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for r in rows:
        cells = [f"{c['mpjpe_rr_cm']:.2f} / {c['self_penetration_max_cm']:.2f} / {c['skate_on_clean_stances_m_s']:.3f}"
                 f" / {c['jitter_x_clean']:.2f}" for c in (r["configs"][n] for n in names)]
        lines.append(f"| {r['run']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    import warp as wp

    import bench_suite as bs
    from warpclean.atomic import write_text_atomic
    from warpclean.train.config import CleanConfig, load_config

    wp.config.log_level = wp.LOG_WARNING
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", help="comma-separated suite runs (default: all)")
    p.add_argument("--widths", default="0.05,0.1", help="low-pass widths to try, FWHM in s (default 0.05,0.1)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "suite")
    p.add_argument("--configs", default="reference_passes,passes_depenetrate,passes_lock",
                   help="training configs (benchmarks/configs/ppo_NAME.toml) whose references to measure beside the "
                        "defaults' (default reference_passes,passes_depenetrate,passes_lock)")
    args = p.parse_args(argv)
    widths = [float(w) for w in args.widths.split(",") if w.strip()]
    configs = {"defaults": CleanConfig(device="cpu")}
    for name in (n.strip() for n in args.configs.split(",") if n.strip()):
        configs[name] = load_config(ROOT / "benchmarks" / "configs" / f"ppo_{name}.toml", CleanConfig(device="cpu"))
    rows = [one_run(r, widths, configs) for r in bs.suite_runs("full", args.runs)]
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "commit": bs.code_commit(),
            "command": " ".join(["bench_reference_passes.py"] + (argv if argv is not None else sys.argv[1:]))}
    write_text_atomic(args.out / "reference_passes.json", json.dumps({**meta, "rows": rows}, indent=1) + "\n")
    table = markdown(rows, widths)
    write_text_atomic(args.out / "reference_passes.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
