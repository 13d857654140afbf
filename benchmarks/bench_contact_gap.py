"""The contact gap's cost on MuJoCo C: the same env built with Newton's 0.1 m gap and with SimCfg.contact_gap,
stepped in alternating rounds in one process (a shared CPU's load changes within minutes; alternating rounds
give both settings the same share of it), with the contacts MuJoCo recorded.

    python benchmarks/bench_contact_gap.py [--num-envs 32] [--steps 40] [--rounds 8] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
os.environ.setdefault("WARP_CACHE_PATH", "/tmp/warpclean_warp_cache")

import numpy as np  # noqa: E402
import torch  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--steps", type=int, default=40, help="env steps per round")
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)

    from warpclean.demos.step_reach import make_demo_clip
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    clip = make_demo_clip()
    settings = {"newton": None, "ours": TrackingEnvCfg().sim.contact_gap}
    envs = {}
    for name, gap in settings.items():
        cfg = TrackingEnvCfg(num_envs=args.num_envs)
        cfg.sim.use_mujoco_cpu, cfg.sim.contact_gap = True, gap
        envs[name] = TrackingEnv(build_reference(clip, cfg.sim.control_hz, "cpu"), cfg, device="cpu", seed=0)
    gen = torch.Generator().manual_seed(0)
    n_act = envs["ours"].num_actions
    actions = [0.3 * torch.randn(args.num_envs, n_act, generator=gen) for _ in range(args.steps)]
    seconds = {name: 0.0 for name in envs}
    recorded = {name: [] for name in envs}
    touching = {name: [] for name in envs}
    for _ in range(args.rounds):
        for name, env in envs.items():
            t = time.perf_counter()
            for a in actions:
                env.step(a)
            seconds[name] += time.perf_counter() - t
            d = env.scene.solver.mj_data
            recorded[name].append(int(d.ncon))
            touching[name].append(int((np.asarray(d.contact.dist[: d.ncon]) < 0.0).sum()))
    res = {
        "cpu": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%d"),
        "threads": torch.get_num_threads(), "num_envs": args.num_envs, "steps_per_round": args.steps,
        "rounds": args.rounds,
        "settings": {name: {
            "contact_gap_m": settings[name],
            "env_steps_per_s": round(args.num_envs * args.steps * args.rounds / seconds[name]),
            "contacts_recorded_mean": round(float(np.mean(recorded[name])), 1),
            "contacts_touching_mean": round(float(np.mean(touching[name])), 1),
        } for name in envs},
    }
    res["speedup"] = round(seconds["newton"] / seconds["ours"], 3)
    print(json.dumps(res, indent=1))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
