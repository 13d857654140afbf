"""Deterministic playback on the training env's worlds against its one-world copy (`TrackingEnv.playback_env`).

    PYTHONPATH=src python benchmarks/bench_playback.py [--clip demo|CLIP.usda] [--policy POLICY.pt] [--num-envs 32]
        [--backend mujoco_c|mujoco_warp] [--device cpu|cuda:0] [--out DIR]

Plays the policy (default: the one shipped for the demo clip) over the whole clip, once on all N worlds (world 0
recorded) and once on the one-world copy; writes the seconds each took, the
env set-up times and the largest body-position gap between the two records per second of the clip to
playback_<device>_<backend>.json in --out.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

import numpy as np  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clip", default="demo")
    p.add_argument("--policy", default=str(ROOT / "assets" / "policies" / "demo_step_reach.pt"))
    p.add_argument("--num-envs", type=int, default=32)
    p.add_argument("--backend", choices=("mujoco_c", "mujoco_warp"), default="mujoco_c")
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = p.parse_args()

    import tempfile

    import warp as wp

    from warpclean.demos.step_reach import make_demo_clip
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv
    from warpclean.io.usd_clip import load_clip
    from warpclean.train.config import CleanConfig
    from warpclean.train.rollout import rollout
    from warpclean.train.runner import train_policy

    clip = make_demo_clip() if args.clip == "demo" else load_clip(args.clip)
    cfg = CleanConfig(device=args.device, max_iterations=0, max_minutes=None, eval_every_s=None)
    cfg.init_policy = args.policy
    cfg.env.num_envs = args.num_envs
    cfg.env.sim.use_mujoco_cpu = args.backend == "mujoco_c"
    wp_device = "cuda:0" if args.device.startswith("cuda") else "cpu"
    reference = build_reference(clip, cfg.env.sim.control_hz, wp_device, cfg.env.termination.rsi_max_penetration)
    t = time.monotonic()
    env = TrackingEnv(reference, cfg.env, device=wp_device, seed=cfg.seed)
    env_s = time.monotonic() - t
    with tempfile.TemporaryDirectory() as run_dir:
        runner, _ = train_policy(env, cfg, Path(run_dir), quiet=True)
    policy = runner.get_inference_policy(device=env.device)
    t = time.monotonic()
    player = env.playback_env()
    copy_s = time.monotonic() - t
    seconds, rolls = {}, {}
    for name, e in (("all_worlds", env), ("one_world", player)):
        rollout(e, policy)  # once to warm up (lazy kernel loads, first graph launch)
        wp.synchronize()
        t = time.monotonic()
        rolls[name] = rollout(e, policy)
        seconds[name] = round(time.monotonic() - t, 3)
    gap = np.linalg.norm(rolls["all_worlds"]["body_pos_w"] - rolls["one_world"]["body_pos_w"], axis=-1).max(axis=(1, 2))
    per_second = [float(gap[i:i + int(reference.fps)].max()) for i in range(0, len(gap), int(reference.fps))]
    result = {"date": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "device": str(wp.get_device(wp_device)),
              "backend": args.backend, "clip": clip.name, "policy": args.policy, "num_envs": args.num_envs,
              "steps": int(len(gap)), "env_setup_s": round(env_s, 3), "one_world_copy_setup_s": round(copy_s, 3),
              "playback_s": seconds, "speedup": round(seconds["all_worlds"] / seconds["one_world"], 2),
              "max_gap_m_per_second": per_second,
              "max_relaxed_error_m": {k: float(r["max_relaxed_d"].max()) for k, r in rolls.items()}}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"playback_{'cuda' if wp_device.startswith('cuda') else 'cpu'}_{args.backend}.json"
    path.write_text(json.dumps(result, indent=1))
    print(json.dumps(result), "->", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
