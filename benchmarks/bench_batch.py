"""Batch benchmark: the shared DeepMimic clips, clean and corrupted, cleaned by `warpclean.batch` on a local Ray with
1 worker slot and with N; clips per hour and the scaling efficiency (rate_N / (N * rate_1)).

    PYTHONPATH=src python benchmarks/bench_batch.py [--clips walk,run,...] [--scale 1,all] [--gpus-per-clip 1]
        [--max-minutes 2] [--num-envs 4096] [--device cuda:0|cpu] [--work DIR] [--out DIR]
    GPU machine, 16 clips on 1 GPU and on all:  --scale 1,all --max-minutes 2
    One GPU shared by two clips at a time:     --scale 1 --gpus-per-clip 0.5
    CPU smoke check (workers = CPUs):          --clips walk,run --device cpu --max-iterations 1 --num-envs 2 --scale 1,2

Clips: humanoid3d_<name>.txt from ../shared (looping ones tiled to --loop-seconds, as `bench_cleanup` does), each
once clean and once corrupted with bench_cleanup's all-artifacts setting; written as USD under --work (outside the
repo: nothing converted from shared/ is committed). Each scale runs the whole batch into a fresh output folder, so no
clip is skipped. `scale` is the GPUs of the local Ray (CPUs when --device cpu, one clip per CPU). Per scale the JSON
in --out has the wall time, clips done and failed, clips per hour and the per-clip wall times; with scale 1 among
them, the efficiency of each other scale.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))
# Ray's workers inherit the environment: make warpclean importable there as it is here
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT / "src"), os.environ.get("PYTHONPATH")) if p)

import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING

from bench_cleanup import ALL, DEEPMIMIC, loop_clip  # noqa: E402

CLIPS = "walk,run,jog,jump,kick,spinkick,punch,dance_a"


def make_clips(names: list[str], work: Path, loop_seconds: float, device: str, seed: int) -> dict[str, Path]:
    from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
    from warpclean.io.deepmimic import load_deepmimic
    from warpclean.io.usd_clip import save_clip

    folder = work / "clips"
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for name in names:
        clean = loop_clip(load_deepmimic(DEEPMIMIC / f"humanoid3d_{name}.txt"), loop_seconds)
        bad = corrupt_clip(clean, CorruptConfig(**ALL, seed=seed, device=device))
        for tag, clip in ((f"{name}_clean", clean), (f"{name}_corrupted", bad)):
            out[tag] = save_clip(clip, folder / f"{tag}.usda", force=True)
    return out


def main(argv=None) -> int:
    import torch

    from warpclean.atomic import write_text_atomic
    from warpclean.batch import BatchConfig, run_batch, summary_table
    from warpclean.train.config import CleanConfig

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clips", default=CLIPS, help="DeepMimic clip names (each clean and corrupted)")
    p.add_argument("--scale", default="1,all", help="comma-separated GPU counts of the local Ray (CPU counts with "
                                                    "--device cpu); 'all' = every GPU (CPU) of the machine")
    p.add_argument("--gpus-per-clip", type=float, default=1.0)
    p.add_argument("--max-minutes", type=float, default=2.0, help="training budget per clip, minutes")
    p.add_argument("--max-iterations", type=int, help="PPO iterations per clip instead of minutes")
    p.add_argument("--num-envs", type=int, help="worlds per clip (default: the env config's 4096)")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--loop-seconds", type=float, default=4.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--pictures", action="store_true", help="filmstrip and GIF in each report (slow on CPU)")
    p.add_argument("--work", type=Path, default=Path("/tmp/warpclean_bench_batch"), help="clips and batch outputs")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "batch")
    args = p.parse_args(argv)

    on_gpu = args.device.startswith("cuda")
    have = torch.cuda.device_count() if on_gpu else os.cpu_count()
    scales = [have if s.strip() == "all" else int(s) for s in args.scale.split(",") if s.strip()]
    args.out.mkdir(parents=True, exist_ok=True)
    names = [c.strip() for c in args.clips.split(",") if c.strip()]
    clips = make_clips(names, args.work, args.loop_seconds, "cuda:0" if on_gpu else "cpu", args.seed)
    card = torch.cuda.get_device_name(0) if on_gpu else platform.processor() or "cpu"
    cfg = CleanConfig(device=args.device, seed=args.seed)
    if args.max_iterations is not None:
        cfg.max_iterations, cfg.max_minutes = args.max_iterations, None
    else:
        cfg.max_minutes = args.max_minutes
    if args.num_envs:
        cfg.env.num_envs = args.num_envs
    if not on_gpu:
        cfg.ppo.num_steps_per_env, cfg.ppo.hidden_dims, cfg.eval_every_s = 4, (64, 64), None  # a smoke check

    runs = []
    for n in scales:
        out_dir = args.work / f"out_{'gpu' if on_gpu else 'cpu'}{n}"
        shutil.rmtree(out_dir, ignore_errors=True)
        bc = BatchConfig(clean=cfg, gpus_per_clip=args.gpus_per_clip if on_gpu else 0.0, cpus_per_clip=1,
                         num_gpus=n if on_gpu else 0, num_cpus=None if on_gpu else n, retries=1,
                         pictures=args.pictures, device=args.device, shipped_policies=False)
        print(f"== scale {n}: {len(clips)} clips", file=sys.stderr, flush=True)
        res = run_batch(clips, out_dir, bc)
        print(summary_table(res.entries), file=sys.stderr)
        done = res.count("done")
        walls = {k: e.get("wall_seconds") for k, e in res.entries.items()}
        runs.append({"scale": n, "clips": len(clips), "done": done, "failed": res.count("failed"),
                     "wall_s": round(res.wall_seconds, 1), "clips_per_hour": round(done / res.wall_seconds * 3600, 2),
                     "clip_wall_s": walls, "errors": {k: e["error"] for k, e in res.entries.items() if e.get("error")}})
    base = next((r for r in runs if r["scale"] == 1), None)
    for r in runs:
        r["efficiency"] = None if base is None or not base["clips_per_hour"] else \
            round(r["clips_per_hour"] / (r["scale"] * base["clips_per_hour"]), 3)
    record = {"date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "card": card,
              "device": args.device, "cores": os.cpu_count(), "command": " ".join(["python", *sys.argv]),
              "gpus_per_clip": args.gpus_per_clip if on_gpu else 0, "budget": {"max_minutes": cfg.max_minutes,
              "max_iterations": cfg.max_iterations, "num_envs": cfg.env.num_envs}, "runs": runs}
    tag = f"batch_{'gpu' if on_gpu else 'cpu'}_{'_'.join(map(str, scales))}"
    write_text_atomic(args.out / f"{tag}.json", json.dumps(record, indent=1) + "\n")
    print("| scale | clips | done | failed | wall s | clips/hour | efficiency |\n|---|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['scale']} | {r['clips']} | {r['done']} | {r['failed']} | {r['wall_s']} | {r['clips_per_hour']} | "
              f"{r['efficiency']} |")
    return 0 if all(r["failed"] == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
