"""Stance hold on the suite's inputs, kinematically: how far `warpclean.stance_hold` moves each input's root back
towards the clean clip's path, and how far it moves the clean clip itself (the drift a capture has of its own).

For every run of `bench_suite.SUITE`: global MPJPE to the clean clip of the input and of the held input, of the held
clean clip, and each one's skate on the clean clip's stances. No training: what the reference a cleanup trains on
looks like with `CleanConfig.hold_stance_feet` (training figures come from bench_suite.py --config
benchmarks/configs/ppo_stance_hold.toml).

    PYTHONPATH=src python benchmarks/bench_stance_hold.py [--runs walk_drift,...] [--out DIR]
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


def one_run(run) -> dict:
    import bench_suite as bs
    from warpclean.analysis.artifacts import analyze
    from warpclean.analysis.mpjpe import clip_mpjpe
    from warpclean.corrupt import CorruptConfig, corrupt_clip
    from warpclean.stance_hold import hold_stance_feet

    clean = bs.load_clean_clip(run.source)
    given = corrupt_clip(clean, CorruptConfig(**run.artifacts, seed=run.seed, device="cpu"))
    held, summary = hold_stance_feet(given)
    held_clean, summary_clean = hold_stance_feet(clean)
    stances = analyze(clean, "cpu").foot_skate_frames
    clips = {"clean": clean, "input": given, "held_input": held, "held_clean": held_clean}
    return {"run": run.name, "artifacts": run.artifacts,
            "global_mpjpe_cm": {k: round(clip_mpjpe(c, clean, "cpu")["global_m"] * 100, 2) for k, c in clips.items()
                                if k != "clean"},
            "skate_on_clean_stances_m_s": {k: round(bs.skate_on(analyze(c, "cpu"), stances) or 0.0, 4)
                                           for k, c in clips.items()},
            "offset_max_m": {"input": summary["offset_max_m"][0], "clean": summary_clean["offset_max_m"][0]}}


def markdown(rows: list[dict]) -> str:
    lines = ["| run | global MPJPE to clean, cm: input / held input / held clean | skate on the clean stances, m/s: "
             "clean / input / held input / held clean | root moved, m: input / clean |", "|---|---|---|---|"]
    for r in rows:
        g, s, o = r["global_mpjpe_cm"], r["skate_on_clean_stances_m_s"], r["offset_max_m"]
        lines.append(f"| {r['run']} | {g['input']:.1f} / {g['held_input']:.1f} / {g['held_clean']:.1f} | "
                     f"{s['clean']:.3f} / {s['input']:.3f} / {s['held_input']:.3f} / {s['held_clean']:.3f} | "
                     f"{o['input']:.2f} / {o['clean']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    import warp as wp

    import bench_suite as bs
    from warpclean.atomic import write_text_atomic

    wp.config.log_level = wp.LOG_WARNING
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", help="comma-separated suite runs (default: all)")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "suite")
    args = p.parse_args(argv)
    rows = [one_run(r) for r in bs.suite_runs("full", args.runs)]
    args.out.mkdir(parents=True, exist_ok=True)
    meta = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "commit": bs.code_commit(),
            "command": " ".join(["bench_stance_hold.py"] + (argv if argv is not None else sys.argv[1:]))}
    write_text_atomic(args.out / "stance_hold.json", json.dumps({**meta, "rows": rows}, indent=1) + "\n")
    table = markdown(rows)
    write_text_atomic(args.out / "stance_hold.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
