"""Where a short warm re-clean's foot skate comes from: per foot, stance runs and sliding frames, against the
previous refinement's and the keyed reference's, beside the blend windows.

    PYTHONPATH=src python benchmarks/reclean_skate.py --first-run FIRST [--seconds 30] [--seed 0] [--out DIR]
        [--no-key-feedforward] [--observe-keys] [--sliding-m-s V]

FIRST is a re-clean bench's step 1 (`bench_reclean.py --first-run`); the keys are the bench's (`default_keys`), the
re-clean's settings `RecleanCfg`'s defaults. The re-clean trains --seconds without checks (0: not at all, the
previous policy as a warm re-clean's first check plays it) and plays its last policy back; printed and written to
reclean_skate.json in --out: the re-clean checks, the blend windows, and per foot of each clip the stance runs
[start, end) and the sliding frames: inner stance frames (those the skate figures measure) where the foot moves
faster than --sliding-m-s (default: the analysis' skate speed, the one `foot_skate_ratio` counts;
0.1 m/s is stricter).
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

from warpclean.analysis.pops import runs_of  # noqa: E402


def per_foot(report, sliding_m_s: float | None = None) -> list[dict]:
    """Per foot of an ArtifactReport: its stance runs and its sliding frames (see the module's docstring)."""
    speed = report.skate_speed_m_s if sliding_m_s is None else sliding_m_s
    out = []
    for f, foot in enumerate(report.foot_names):
        sliding = report.foot_skate_frames[:, f] & (report.foot_speed_m_s[:, f] > speed)
        out.append({"foot": "/".join(foot), "stance_runs": runs_of(report.foot_stance[:, f]),
                    "sliding_frames": np.flatnonzero(sliding).tolist()})
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--first-run", required=True)
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--no-key-feedforward", dest="key_feedforward", action="store_false",
                   help="keyed joints' velocity not fed into their PD targets (RecleanCfg.key_velocity_feedforward)")
    p.add_argument("--sliding-m-s", type=float, help="foot speed above which a stance frame slides")
    p.add_argument("--observe-keys", action="store_true",
                   help="the warm start observes the keys too (RecleanCfg.observe_keys_when_warm)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = p.parse_args()

    from bench_reclean import default_keys

    from warpclean.analysis.artifacts import analyze
    from warpclean.atomic import write_text_atomic
    from warpclean.io.usd_clip import load_clip
    from warpclean.keys import inside_windows
    from warpclean.keys.reclean import RecleanCfg, reclean, warm_start_config

    first = Path(args.first_run)
    refined = load_clip(first / "refined.usda")
    layer = default_keys(refined)
    rcfg = RecleanCfg(key_velocity_feedforward=args.key_feedforward, observe_keys_when_warm=args.observe_keys)
    cfg = warm_start_config(first)
    cfg.device, cfg.seed, cfg.eval_every_s = args.device, args.seed, None
    if args.seconds > 0:
        cfg.max_minutes, cfg.max_iterations = args.seconds / 60.0, None
    else:
        cfg.max_minutes, cfg.max_iterations = None, 0
    with tempfile.TemporaryDirectory() as run_dir:
        result = reclean(refined, layer, first, Path(run_dir) / "reclean", rcfg, cfg, quiet=True)
    wp_device = "cuda:0" if args.device.startswith("cuda") else "cpu"
    reports = {"previous": result.before, "reclean": result.after,
               "keyed_reference": analyze(result.blended, device=wp_device)}
    out = {"first_run": str(first), "seconds": args.seconds, "seed": args.seed,
           "key_feedforward": args.key_feedforward, "observe_keys": args.observe_keys,
           "checks": result.checks.lines(),
           "blend_windows": runs_of(inside_windows(layer, refined, rcfg.window_s)),
           "keys": {f"{n}/{j}": [int(f) for f in k.frames] for n, js in layer.keys.items() for j, k in js.items()},
           **{name: {"foot_skate_m_s": r.summary.foot_skate_m_s, "foot_skate_ratio": r.summary.foot_skate_ratio,
                     "feet": per_foot(r, args.sliding_m_s)} for name, r in reports.items()}}
    for line in out["checks"]:
        print(line)
    print("blend windows", out["blend_windows"], "keys", out["keys"])
    for name in reports:
        print(name, f"skate {out[name]['foot_skate_m_s']:.4f} m/s, ratio {out[name]['foot_skate_ratio']:.4f}")
        for foot in out[name]["feet"]:
            print(f"  {foot['foot']}: stance {foot['stance_runs']}, sliding at {foot['sliding_frames']}")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    write_text_atomic(Path(args.out) / "reclean_skate.json", json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
