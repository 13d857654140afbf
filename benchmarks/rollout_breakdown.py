"""Where a bench_cleanup run's playback leaves its reference: per control step, the bodies furthest off.

    PYTHONPATH=src python benchmarks/rollout_breakdown.py OUT/runs/jump_all [--seed 0] [--every 2]
        [--run jump_all] [--clip jump]   (a copied run directory: name its run)

Reads the run's `rollout.npz` (the deterministic playback from frame 0 that `clean()` keeps), rebuilds the run's
corrupted reference the way bench_cleanup made it (the clean DeepMimic clip, tiled, `corrupt_clip` with the run's
artifacts and seed) and prints, per control step: the max relaxed error the env measured, the pelvis height and
forward position of the simulation, the corrupted reference and the clean original, the feet heights, and the
three bodies furthest from the reference. Made to find why a playback is lost (benchmarks/RESULTS.md: the
corrupted jump's crouch held 20 cm up while the simulated one crouches like the clean clip).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from bench_cleanup import corrupted, every_run, load_clean_clip  # also puts src/ on the path

from warpclean.clip import Clip
from warpclean.retime import resample
from warpclean.kinematics import body_transforms


def breakdown(sim_pos: np.ndarray, relaxed: np.ndarray, reference: Clip, clean: Clip, control_hz: float,
              worst: int = 3) -> list[dict]:
    """One row per control step k of a one-character playback: body positions `sim_pos` [K, B, 3] and the env's
    max relaxed error `relaxed` [K] against `reference` (the clip trained on) and `clean` (its clean original),
    both resampled to `control_hz`."""
    ref_pos, _ = body_transforms(resample(reference, control_hz).characters[0], "cpu")
    clean_pos, _ = body_transforms(resample(clean, control_hz).characters[0], "cpu")
    names = reference.characters[0].character.body_names
    feet = [names.index(n) for n in ("right_foot", "left_foot") if n in names]
    k = min(sim_pos.shape[0], ref_pos.shape[0], clean_pos.shape[0])
    err = np.linalg.norm(sim_pos[:k] - ref_pos[:k], axis=-1)  # [K, B] world-space joint error, unrelaxed
    rows = []
    for s in range(k):
        order = np.argsort(-err[s])[:worst]
        rows.append({"step": s, "relaxed_m": float(relaxed[s]),
                     "pelvis_z_m": {"sim": float(sim_pos[s, 0, 2]), "reference": float(ref_pos[s, 0, 2]),
                                    "clean": float(clean_pos[s, 0, 2])},
                     "pelvis_x_m": {"sim": float(sim_pos[s, 0, 0]), "reference": float(ref_pos[s, 0, 0]),
                                    "clean": float(clean_pos[s, 0, 0])},
                     "feet_z_m": {"sim": sim_pos[s, feet, 2].tolist(), "reference": ref_pos[s, feet, 2].tolist()},
                     "worst": [(names[j], float(err[s, j])) for j in order]})
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, help="a bench_cleanup run directory (OUT/runs/NAME) with rollout.npz")
    p.add_argument("--run", help="the bench_cleanup run name (default: the directory's name, e.g. jump_all)")
    p.add_argument("--clip", help="DeepMimic clip name (default: the run name's first part)")
    p.add_argument("--seed", type=int, default=0, help="the run's --seed")
    p.add_argument("--loop-seconds", type=float, default=4.0)
    p.add_argument("--control-hz", type=float, default=30.0)
    p.add_argument("--every", type=int, default=1, help="print every n-th step")
    args = p.parse_args(argv)
    name = args.run or args.run_dir.name  # a copied run directory keeps its run name only here
    clip_name = args.clip or name.split("_")[0]
    runs = {run: artifacts for run, _, artifacts in every_run([clip_name])}
    if name not in runs or not (args.run_dir / "rollout.npz").is_file():
        print(f"error: {args.run_dir}: not a bench_cleanup run of {clip_name} ({name!r}) with a rollout.npz",
              file=sys.stderr)
        return 2
    clean = load_clean_clip(clip_name, args.loop_seconds)
    bad = corrupted(clean, runs[name], args.seed, "cpu")
    roll = np.load(args.run_dir / "rollout.npz")
    rows = breakdown(roll["body_pos_w"][:, 0], roll["max_relaxed_d"][:, 0], bad, clean, args.control_hz)
    for r in rows[::args.every]:
        z, x, f = r["pelvis_z_m"], r["pelvis_x_m"], r["feet_z_m"]
        print(f"{r['step']:4d} relaxed {r['relaxed_m']:.3f} | pelvis z sim {z['sim']:.2f} ref {z['reference']:.2f} "
              f"clean {z['clean']:.2f} | x sim {x['sim']:+.2f} ref {x['reference']:+.2f} clean {x['clean']:+.2f} | "
              f"feet z sim {','.join(f'{v:.2f}' for v in f['sim'])} ref {','.join(f'{v:.2f}' for v in f['reference'])}"
              f" | " + " ".join(f"{b}={e:.2f}" for b, e in r["worst"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
