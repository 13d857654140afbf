"""The separation pre-pass (`warpclean.edit.separate`, `clean --separate-characters`) on the multi-character clips.

Per clip and tolerance: the worst inter-character depth before and after, the rounds it took, how far each character
was moved and how fast the offset changes (a change of path the physics must walk), and what it does to the
reference's foot skate (the offset slides planted feet). Kinematic only, seconds on a CPU:

    PYTHONPATH=src:benchmarks python benchmarks/bench_separate.py --out benchmarks/results/s29_cpu/separate.json

The DeepMimic clips (cross, cross_near, punch, punch_torso) need ../shared/ (see bench_multi.py).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def measure(clip, before, cfg, device) -> dict:
    """One setting on `clip`, whose own analysis summary is `before`."""
    from warpclean.analysis.artifacts import analyze, summarize
    from warpclean.edit.separate import separate_characters

    t0 = time.perf_counter()
    moved, report = separate_characters(clip, cfg, device)
    seconds = time.perf_counter() - t0
    speed = np.linalg.norm(np.diff(report.offsets_m, axis=0), axis=-1) * clip.fps  # [T-1, M]
    after = summarize(analyze(moved, device))
    return dict(report.to_json(), seconds=round(seconds, 2),
                offset_speed_max_m_s=float(speed.max(initial=0.0)),
                offset_end_m=[float(v) for v in np.linalg.norm(report.offsets_m[[0, -1]], axis=-1).max(axis=0)],
                reference_foot_skate_before_m_s=before.foot_skate_m_s,
                reference_foot_skate_after_m_s=after.foot_skate_m_s,
                analysis_inter_before_m=before.inter_penetration_max_m,
                analysis_inter_after_m=after.inter_penetration_max_m)


def main(argv=None) -> int:
    from bench_multi import make_clips
    from warpclean.analysis.artifacts import analyze, summarize
    from warpclean.edit.separate import SeparationCfg

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", default="duo,duo_push,cross,cross_near,punch,punch_torso")
    ap.add_argument("--tolerances", default="0.03,0.01", help="comma-separated tolerance_m values")
    ap.add_argument("--smooth", default="0.5", help="comma-separated smooth_s values")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)

    rows = []
    for name, clip, _ in make_clips(args.clips.split(",")):
        before = summarize(analyze(clip, args.device))  # the input's figures, the same for every setting
        for tol in (float(v) for v in args.tolerances.split(",")):
            for smooth in (float(v) for v in args.smooth.split(",")):
                cfg = SeparationCfg(enabled=True, tolerance_m=tol, smooth_s=smooth)
                row = dict(clip=name, frames=clip.frames, fps=clip.fps, config=asdict(cfg),
                           **measure(clip, before, cfg, args.device))
                rows.append(row)
                print(f"{name:12s} tol {tol:.3f} sigma {smooth:.2f}s: {100 * row['inter_depth_before_max_m']:.1f} -> "
                      f"{100 * row['inter_depth_after_max_m']:.1f} cm in {row['iterations']} rounds, moved "
                      f"{', '.join(f'{100 * v:.1f}' for v in row['offset_max_m'])} cm, "
                      f"<= {row['offset_speed_max_m_s']:.2f} m/s, reference skate "
                      f"{row['reference_foot_skate_before_m_s']:.3f} -> "
                      f"{row['reference_foot_skate_after_m_s']:.3f} m/s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps({"date": time.strftime("%Y-%m-%d"), "device": args.device, "rows": rows}, indent=1))
    tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
