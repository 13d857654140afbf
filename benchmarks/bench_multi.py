"""Two-character cleanup benchmark: MAPPO beside the single shared policy on clips with inter-penetration.

Clips: the duo demo (`warpclean demo --duo`), its clean version as a control (`duo_clean`: the walkers 0.9 m apart,
no push; does the pair play when nothing makes them collide?), the push without the walk-through (`duo_push`: paths
0.45 m apart, so torsos and legs pass clear; A's hand goes 6 cm into B's chest, and the feet brush, 4.8 cm, under
it), crossing walkers (two shared DeepMimic walks composed face to face with their paths crossing, torsos 18 cm
through each other; `cross_near`: the same walkers 0.4 m apart sideways, the torsos clear but the left shoulders,
1-3 cm apart sideways, passing through each other: the upper arms 8 cm deep) and two DeepMimic punchers face to
face, 0.68 m apart, whose punching arms meet about 4 cm inside each other (measured: 0.5 m apart gives 9 cm
thigh-into-thigh, 0.8 m none; the inter-character worst pair is the two right upper arms: the shared punch is a jab
at head height), and the issue's punch that lands 5 cm inside the other's torso (`punch_torso`,
benchmarks/punch_clip.py: the jab aimed at the chest of a receiver standing in the clip's first pose). Per clip and
algorithm (MAPPO, `--shared-policy`), the same budget: wall minutes, whole clip played without a reset,
inter-character rho max before/after (target <= 1 cm), per character self-penetration, foot skate and MPJPE to the
clean originals (for the composed clips: the composed clean inputs).

    PYTHONPATH=src python benchmarks/bench_multi.py [--clips duo,cross,punch] [--algos mappo,shared]
        [--max-minutes 10] [--num-envs 2048] [--device cuda:0|cpu] [--out DIR]
    CPU smoke check: --clips duo --max-minutes 0.2 --num-envs 2 --device cpu
    CPU figures: --device cpu (warpclean clean's CPU settings: MuJoCo C, 32 worlds x 24 steps)
    Longer budgets: --resume continues the run directories under --out; --init-from DIR starts new ones from the
        runs under an earlier --out (e.g. a played policy under another --config; --max-minutes 0.01 plays it back
        with next to no training)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# WARPCLEAN_DEEPMIMIC_DIR: the GPU machine gets the clips as a carried folder (it has no ../shared)
SHARED = Path(os.environ.get("WARPCLEAN_DEEPMIMIC_DIR", ROOT.parent / "shared" / "data" / "motions" / "deepmimic"))
sys.path.insert(0, str(ROOT / "src"))

# The crossing walkers' paths, sideways apart (m): 0.05, the torsos through each other; 0.4, the torsos clear and the
# left shoulders meeting head-on (upper arms 8 cm deep).
CROSS_SIDEWAYS_M = {"cross": 0.05, "cross_near": 0.4}


def make_clips(names: list[str]):
    """(name, clip with the artifact, clean reference) per requested clip."""
    from warpclean.edit.compose import Placement, compose_clips
    from warpclean.demos.duo import CleanDuoConfig, DuoConfig, make_duo_clip
    from warpclean.io.deepmimic import load_deepmimic

    out = []
    for name in names:
        if name == "duo":
            out.append(("duo", make_duo_clip(), make_duo_clip(CleanDuoConfig())))
        elif name == "duo_clean":  # the control: the same walkers 0.9 m apart, nobody pushes (no artifact)
            clean = make_duo_clip(CleanDuoConfig())
            out.append(("duo_clean", clean, clean))
        elif name == "duo_push":  # the push without the walk-through: paths 0.45 m apart, A's hand 6 cm in B's chest
            out.append(("duo_push", make_duo_clip(DuoConfig(pass_gap_m=0.45)), make_duo_clip(CleanDuoConfig())))
        elif name in CROSS_SIDEWAYS_M and SHARED.exists():
            walk = load_deepmimic(SHARED / "humanoid3d_walk.txt")
            # B walks towards A along a line CROSS_SIDEWAYS_M[name] to the side of A's
            side = CROSS_SIDEWAYS_M[name]
            clip = compose_clips([walk, walk], [Placement(), Placement(offset_m=(1.4, side, 0.0), yaw_deg=180.0)])
            # each walker's clean original is its own input: only the placement put them into each other
            out.append((name, clip, clip))
        elif name == "punch" and SHARED.exists():
            punch = load_deepmimic(SHARED / "humanoid3d_punch.txt")
            clip = compose_clips([punch, punch], [Placement(), Placement(offset_m=(0.68, 0.0, 0.0), yaw_deg=180.0)])
            out.append(("punch", clip, clip))
        elif name == "punch_torso" and SHARED.exists():  # the punch: the fist 5 cm inside a standing torso
            from punch_clip import punch_into_torso

            clip, _ = punch_into_torso(load_deepmimic(SHARED / "humanoid3d_punch.txt"), depth_m=0.05)
            out.append(("punch_torso", clip, clip))  # the placement is the artifact: each motion is its own original
    return out


CURVE_MARKS_CPU = (10, 20, 30, 40, 50, 60)  # train minutes
CURVE_MARKS_GPU = (1, 2, 3, 4, 5, 6, 8, 10)


def learning_curve(evaluations: list[dict], marks_minutes=CURVE_MARKS_CPU) -> dict:
    """What the deterministic playbacks had reached by each mark of training time: the most control steps played
    before tracking was lost, "whole" once one played the clip through. Marks more than a minute past the last
    evaluation (the training's end) are left out. The tables of benchmarks/RESULTS.md compare algorithms by these;
    the first whole playback is the runner's own record (`first_full_play_train_s`)."""
    def reach(evs):
        if any(e["lost_at_step"] is None for e in evs):
            return "whole"
        return max((e["lost_at_step"] for e in evs), default=None)

    last = max((e["train_seconds"] for e in evaluations), default=0.0)
    return {str(m): reach([e for e in evaluations if e["train_seconds"] <= 60.0 * m])
            for m in marks_minutes if 60.0 * m <= last + 60.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--clips", default="duo,cross,punch,punch_torso")
    ap.add_argument("--algos", default="mappo,shared")
    ap.add_argument("--max-minutes", type=float, default=10.0)
    ap.add_argument("--num-envs", type=int, help="worlds (default 2048 on a GPU, warpclean clean's 32 on the CPU)")
    ap.add_argument("--device", default="cuda:0", help="cuda:0 or cpu")
    ap.add_argument("--out", default="benchmarks/results/multi")
    ap.add_argument("--config", help="TOML over the CleanConfig defaults (benchmarks/configs/ppo_*.toml)")
    ap.add_argument("--resume", action="store_true", help="continue each run directory under --out from its last "
                    "checkpoint to --max-minutes of training in all (wall_minutes then counts this call only)")
    ap.add_argument("--init-from", help="fine-tune each run from the run directory of the same clip and algorithm "
                    "under this earlier --out (its latest checkpoint, optimiser included, and its best evaluated "
                    "actor): e.g. a played policy under another --config")
    args = ap.parse_args(argv)
    if args.init_from and args.resume:
        ap.error("--init-from starts new run directories; --resume continues existing ones")

    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    from warpclean.analysis.mpjpe import clip_mpjpe, per_character_mpjpe
    from warpclean.train.clean import clean
    from warpclean.train.config import CleanConfig, load_config

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dev = "cuda:0" if args.device.startswith("cuda") else "cpu"
    rows = []
    for name, clip, reference in make_clips(args.clips.split(",")):
        for algo in args.algos.split(","):
            cfg = load_config(args.config, CleanConfig(device=args.device, max_minutes=args.max_minutes,
                                                       shared_policy=(algo == "shared")))
            if dev == "cpu":  # what `warpclean clean` runs on the CPU
                from warpclean.train.file_job import size_for_device

                size_for_device(cfg, None)
            else:
                cfg.env.num_envs = 2048
            if args.num_envs:
                cfg.env.num_envs = args.num_envs
            run_name = f"run_{name}_{algo}"
            if args.init_from:
                src = Path(args.init_from) / run_name
                cfg.init_policy, cfg.init_actor = str(src / "checkpoints" / "latest.pt"), str(src / "best_actor.pt")
            t0 = time.monotonic()
            try:
                res = clean(clip, cfg, out / run_name, quiet=True, resume=args.resume)
            except Exception as err:  # a failed run is recorded, the others go on
                rows.append({"clip": name, "algo": algo, "error": f"{type(err).__name__}: {err}",
                             "trace": traceback.format_exc(limit=3)})
                continue
            before, after = res.before.to_json()["summary"], res.after.to_json()["summary"]
            row = {"clip": name, "algo": algo, "device": str(wp.get_device(dev)), "date": time.strftime("%Y-%m-%d"),
                   "wall_minutes": round((time.monotonic() - t0) / 60.0, 3), "resumed": args.resume,
                   "init_from": args.init_from, "config": args.config,
                   "train_minutes": round(res.train_seconds / 60.0, 3), "iterations": res.iterations,
                   "whole_clip_played": res.lost_at_frame is None, "lost_at_frame": res.lost_at_frame,
                   "inter_rho_max_before_m": before["inter_penetration_max_m"],
                   "inter_rho_max_after_m": after["inter_penetration_max_m"], "before": before, "after": after}
            summary = json.loads((res.run_dir / "result.json").read_text())
            # a GPU run learns in minutes, the CPU's in tens of them: marks that say something about each
            marks = CURVE_MARKS_GPU if str(dev).startswith("cuda") else CURVE_MARKS_CPU
            row["best_reached_by_train_minutes"] = learning_curve(summary["evaluations"], marks)
            first = summary["first_full_play_train_s"]  # named as bench_cleanup.py names it
            row["first_full_play_train_minutes"] = None if first is None else round(first / 60.0, 3)
            row["mpjpe_to_clean"] = clip_mpjpe(res.refined, reference, dev)
            row["mpjpe_to_clean_per_character"] = per_character_mpjpe(res.refined, reference, dev)
            row["self_penetration_max_after_m"] = dict(zip(res.after.characters,
                                                           res.after.self_penetration_m.max(axis=0).tolist()))
            # who fell: a walker's pelvis near the ground says more than a small inter-character rho after
            row["root_height_min_after_m"] = dict(zip(res.after.characters,
                                                      res.after.root_height_m.min(axis=0).tolist()))
            rows.append(row)
            (out / f"{name}_{algo}.json").write_text(json.dumps(row, indent=1))
    (out / "multi.json").write_text(json.dumps(rows, indent=1))
    for r in rows:
        if "error" in r:
            print(f"{r['clip']:>6} {r['algo']:>6}  FAILED {r['error']}")
        else:
            print(f"{r['clip']:>6} {r['algo']:>6}  {r['wall_minutes']:.2f} min  played={r['whole_clip_played']}  "
                  f"inter rho {r['inter_rho_max_before_m']} -> {r['inter_rho_max_after_m']} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
