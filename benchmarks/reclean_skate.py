"""Where a short warm re-clean's foot skate comes from: per foot, stance runs and sliding frames, against the
previous refinement's.

    PYTHONPATH=src python benchmarks/reclean_skate.py --first-run FIRST [--seconds 30] [--seed 0] [--out DIR]

FIRST is a re-clean bench's step 1 (`bench_reclean.py --first-run`); the keys are the bench's (`default_keys`). The
re-clean trains --seconds without checks and plays its last policy back; printed and written to
reclean_skate.json in --out: the re-clean checks, and per foot of both clips the stance runs [start, end) and the
skate frames (inner stance frames) where the foot moves faster than 0.1 m/s.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

import numpy as np  # noqa: E402

SLIDING_M_S = 0.1


def per_foot(report) -> list[dict]:
    out = []
    for f, foot in enumerate(report.foot_names):
        edges = np.flatnonzero(np.diff(np.r_[0, report.foot_stance[:, f].astype(int), 0]))
        sliding = report.foot_skate_frames[:, f] & (report.foot_speed_m_s[:, f] > SLIDING_M_S)
        out.append({"foot": "/".join(foot), "stance_runs": [[int(a), int(b)] for a, b in zip(edges[::2], edges[1::2])],
                    "sliding_frames": np.flatnonzero(sliding).tolist()})
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--first-run", required=True)
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = p.parse_args()

    from bench_reclean import default_keys

    from warpclean.analysis.artifacts import analyze
    from warpclean.io.usd_clip import load_clip
    from warpclean.train.reclean import RecleanCfg, reclean, warm_start_config

    first = Path(args.first_run)
    refined = load_clip(first / "refined.usda")
    layer = default_keys(refined)
    cfg = warm_start_config(first)
    cfg.device, cfg.seed = args.device, args.seed
    cfg.max_minutes, cfg.max_iterations, cfg.eval_every_s = args.seconds / 60.0, None, None
    with tempfile.TemporaryDirectory() as run_dir:
        result = reclean(refined, layer, first, Path(run_dir) / "reclean", RecleanCfg(), cfg, quiet=True)
    wp_device = "cuda:0" if args.device.startswith("cuda") else "cpu"
    reports = {"previous": analyze(refined, device=wp_device), "reclean": analyze(result.refined, device=wp_device)}
    out = {"first_run": str(first), "seconds": args.seconds, "seed": args.seed, "checks": result.checks.lines(),
           **{name: {"foot_skate_m_s": r.summary.foot_skate_m_s, "feet": per_foot(r)} for name, r in reports.items()}}
    for line in out["checks"]:
        print(line)
    for name in reports:
        print(name, f"skate {out[name]['foot_skate_m_s']:.4f} m/s")
        for foot in out[name]["feet"]:
            print(f"  {foot['foot']}: stance {foot['stance_runs']}, sliding > {SLIDING_M_S} m/s at "
                  f"{foot['sliding_frames']}")
    path = Path(args.out)
    path.mkdir(parents=True, exist_ok=True)
    (path / "reclean_skate.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
