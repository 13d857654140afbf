"""Env throughput: the full tracking env step (our kernels + physics + resets) beside raw Newton stepping.

    python benchmarks/bench_env.py [--num-envs 4096] [--steps 200] [--device cuda:0]
        [--physics auto|mujoco-warp|mujoco-c] [--contact-gap M|newton] [--out FILE.json]

Raw stepping = the same scene's captured substep loop alone (scene.simulate()), the same substeps per control step.
With policy inference included (--policy), an MLP of the training size acts on the observations too.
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

import torch  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING


def _sync(device):
    wp.synchronize_device(device)
    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--num-envs", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--device", default="cuda:0" if wp.is_cuda_available() else "cpu")
    ap.add_argument("--policy", action="store_true", help="include a 1024-512 MLP forward pass per step")
    ap.add_argument("--characters", type=int, default=1, help="characters per world (copies of the demo performer "
                                                               "0.6 m apart, close enough to touch)")
    ap.add_argument("--physics", choices=["auto", "mujoco-warp", "mujoco-c"], default="auto",
                    help="auto: MuJoCo C on the CPU device, mujoco-warp on CUDA")
    ap.add_argument("--contact-gap", default=None,
                    help="SimCfg.contact_gap in m, or 'newton' for Newton's own (default: the config's)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)

    from warpclean.demos.step_reach import make_demo_clip
    from warpclean.env.config import TrackingEnvCfg
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv

    t0 = time.perf_counter()
    clip = make_demo_clip()
    if args.characters > 1:
        import numpy as np

        base = clip.characters[0]
        clip.characters = []
        for i in range(args.characters):
            c = base.copy()
            c.name, c.root_pos_w = f"P{i}", c.root_pos_w + np.array([0.0, 0.6 * i, 0.0])
            clip.characters.append(c)
    cfg = TrackingEnvCfg(num_envs=args.num_envs)
    cfg.sim.use_mujoco_cpu = {"auto": None, "mujoco-warp": False, "mujoco-c": True}[args.physics]
    if args.contact_gap is not None:
        cfg.sim.contact_gap = None if args.contact_gap == "newton" else float(args.contact_gap)
    ref = build_reference(clip, cfg.sim.control_hz, args.device)
    env = TrackingEnv(ref, cfg, device=args.device, seed=0)
    build_s = time.perf_counter() - t0
    dev = env.device
    gen = torch.Generator(device=dev).manual_seed(0)
    mlp = None
    if args.policy:
        mlp = torch.nn.Sequential(torch.nn.Linear(env.obs.shape[1], 1024), torch.nn.ReLU(), torch.nn.Linear(1024, 512),
                                  torch.nn.ReLU(), torch.nn.Linear(512, env.num_actions)).to(dev)

    def act(obs):
        if mlp is not None:
            with torch.inference_mode():
                return mlp(obs["policy"])
        return 0.3 * torch.randn(env.num_envs, env.num_actions, device=dev, generator=gen)

    obs = env.get_observations()
    for _ in range(10):  # warm-up (lazy loads)
        obs, *_ = env.step(act(obs))
    _sync(args.device)
    t = time.perf_counter()
    resets = 0
    for _ in range(args.steps):
        obs, _, dones, _ = env.step(act(obs))
        resets += int(dones.sum())
    _sync(args.device)
    env_s = time.perf_counter() - t

    scene = env.scene
    for _ in range(5):
        scene.simulate()
    _sync(args.device)
    t = time.perf_counter()
    for _ in range(args.steps):
        scene.simulate()
    _sync(args.device)
    raw_s = time.perf_counter() - t

    n = args.num_envs
    res = {
        "device": str(wp.get_device(args.device)),
        "gpu": torch.cuda.get_device_name(0) if str(args.device).startswith("cuda") else platform.processor(),
        "date": time.strftime("%Y-%m-%d"),
        "num_envs": n, "characters_per_world": args.characters, "steps": args.steps, "substeps": cfg.sim.substeps, "physics_hz": 1.0 / cfg.sim.physics_dt,
        "policy_in_loop": bool(args.policy), "mujoco_c": cfg.sim.mujoco_cpu_on(args.device),
        "contact_gap_m": cfg.sim.contact_gap, "cuda_graph": scene.graph is not None,
        "build_s": round(build_s, 2),
        "env_steps_per_s": round(n * args.steps / env_s),
        "agent_steps_per_s": round(n * args.characters * args.steps / env_s),
        "raw_control_steps_per_s": round(n * args.steps / raw_s),
        "raw_physics_steps_per_s": round(n * args.steps * cfg.sim.substeps / raw_s),
        "ratio_env_to_raw": round(raw_s / env_s, 3),
        "resets_per_step": round(resets / args.steps, 2),
    }
    print(json.dumps(res, indent=1))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
