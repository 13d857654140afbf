"""How far one PPO update moves the policy (KL) for network sizes, action stds and learning rates, on one clip.

rsl-rl's adaptive schedule divides the lr by 1.5 whenever a minibatch's KL exceeds 2 x desired_kl; if even the
floor lr (1e-5) overshoots, the lr is pinned there. Per setting: two iterations (the first fills the observation
normaliser), then the KL between the policy that collected the second batch and the policy after its update.

    PYTHONPATH=src python benchmarks/bench_ppo_kl.py [--clip demo|FILE.usda] [--num-envs 32] [--steps 24]
        [--device cpu|cuda:0] [--out benchmarks/results/ppo_kl.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("WARP_CACHE_PATH", str(ROOT / ".warp_cache"))

import torch  # noqa: E402
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING

SETTINGS = [((1024, 512), "relu", 0.5), ((1024, 512), "relu", 1.0), ((512, 256, 128), "elu", 0.5),
            ((512, 256, 128), "elu", 1.0)]
LRS = (1e-5, 1e-4, 1e-3)


def update_kl(env, hidden, activation, std, lr, steps) -> float:
    from warpclean.train.config import CleanConfig
    from warpclean.train.budgeted import make_runner_class as _make_runner_class, rsl_rl_train_cfg

    cfg = CleanConfig().ppo
    cfg.num_steps_per_env, cfg.hidden_dims, cfg.activation, cfg.init_std = steps, hidden, activation, std
    cfg.learning_rate, cfg.schedule = lr, "fixed"
    torch.manual_seed(0)
    env.reset(torch.ones(env.num_envs, dtype=torch.bool, device=env.device))
    runner = _make_runner_class()(env, rsl_rl_train_cfg(cfg), log_dir=None, device=env.device)
    alg = runner.alg
    kl = None
    for _ in range(2):
        obs = env.get_observations()
        alg.train_mode()
        with torch.inference_mode():
            for _ in range(steps):
                obs, r, d, ex = env.step(alg.act(obs))
                alg.process_env_step(obs, r, d, ex)
            alg.compute_returns(obs)
        stored = alg.storage.observations.flatten(0, 1)
        old = tuple(p.flatten(0, 1).clone() for p in alg.storage.distribution_params)
        alg.update()
        with torch.inference_mode():
            alg.actor(stored, stochastic_output=True)
            kl = float(alg.actor.get_kl_divergence(old, alg.actor.output_distribution_params).mean())
    return kl


def main(argv=None) -> int:
    from warpclean.demos.step_reach import make_demo_clip
    from warpclean.env.reference import build_reference
    from warpclean.env.tracking_env import TrackingEnv
    from warpclean.io.usd_clip import load_clip
    from warpclean.train.config import CleanConfig

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clip", default="demo")
    p.add_argument("--num-envs", type=int, default=32)
    p.add_argument("--steps", type=int, default=24)
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "ppo_kl.json")
    args = p.parse_args(argv)
    clip = make_demo_clip() if args.clip == "demo" else load_clip(args.clip)
    cfg = CleanConfig().env
    cfg.num_envs = args.num_envs
    ref = build_reference(clip, cfg.sim.control_hz, args.device, cfg.termination.rsi_max_penetration)
    env = TrackingEnv(ref, cfg, device=args.device, seed=0)
    rows = []
    for hidden, act, std in SETTINGS:
        row = {"hidden_dims": list(hidden), "activation": act, "init_std": std,
               "kl": {f"{lr:g}": round(update_kl(env, hidden, act, std, lr, args.steps), 5) for lr in LRS}}
        print(row, flush=True)
        rows.append(row)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    from warpclean.atomic import write_text_atomic

    write_text_atomic(args.out, json.dumps({"clip": clip.name, "num_envs": args.num_envs, "steps": args.steps,
                                            "device": args.device, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
