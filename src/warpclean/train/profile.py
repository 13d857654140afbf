"""`CleanConfig.profile`: where one env step's time goes, per phase and (on CUDA) per kernel, on the device in use."""

from __future__ import annotations

import json
import time
from pathlib import Path

import torch
import warp as wp

from ..atomic import write_text_atomic


def _sync(env) -> None:
    wp.synchronize_device(env.wp_device)
    if env.wp_device.is_cuda:
        torch.cuda.synchronize()


def profile_env_step(env, policy, run_dir: Path, steps: int = 20) -> dict:
    """Time `steps` env steps phase by phase (policy, PD targets, physics, reward, reset+observe).

    Phases are separated by device synchronisations, so their sum is a little above an unprofiled step. On CUDA,
    Warp's kernel timing (`wp.timing_begin`) also lists every kernel launched in those steps (ours and the solver's).
    """
    phases = {"policy": 0.0, "pd_targets": 0.0, "physics": 0.0, "reward_termination": 0.0, "reset_observe": 0.0}
    obs = env.get_observations()
    kernel_rows = []
    if env.wp_device.is_cuda:
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
    for _ in range(steps):
        _sync(env)
        t = time.perf_counter()
        with torch.inference_mode():
            actions = policy(obs)
        _sync(env)
        t1 = time.perf_counter()
        phases["policy"] += t1 - t
        actions_wp = wp.from_torch(actions.detach().reshape(env.num_agents, env.num_actions_per_agent).contiguous())
        env._apply_actions(actions_wp)
        _sync(env)
        t2 = time.perf_counter()
        phases["pd_targets"] += t2 - t1
        env.scene.simulate()
        _sync(env)
        t3 = time.perf_counter()
        phases["physics"] += t3 - t2
        env.frame += 1
        env.episode_length_buf += 1
        env._gather()
        env._reward_and_termination(actions_wp)
        _sync(env)
        t4 = time.perf_counter()
        phases["reward_termination"] += t4 - t3
        done = env.terminated_agent.any(dim=1) | (env.frame >= env.reference.frames - 1).any(dim=1)
        if done.any():
            env.reset(done, random_start=True)
        else:
            env._observe()
        obs = env.get_observations()
        _sync(env)
        phases["reset_observe"] += time.perf_counter() - t4
    if env.wp_device.is_cuda:
        results = wp.timing_end()
        agg: dict[str, list[float]] = {}
        for r in results:
            agg.setdefault(r.name, []).append(r.elapsed)
        kernel_rows = sorted(({"kernel": k, "calls": len(v), "ms_per_step": sum(v) / steps} for k, v in agg.items()),
                             key=lambda row: -row["ms_per_step"])
    total = sum(phases.values())
    out = {"device": str(env.wp_device), "num_envs": env.num_envs, "steps": steps,
           "phases_ms_per_step": {k: 1e3 * v / steps for k, v in phases.items()},
           "step_ms": 1e3 * total / steps, "env_steps_per_s": env.num_envs * steps / total,
           "kernels": kernel_rows[:40]}
    write_text_atomic(Path(run_dir) / "profile.json", json.dumps(out, indent=1))
    return out


def profile_table(prof: dict) -> str:
    lines = [f"profile on {prof['device']}, {prof['num_envs']} worlds: {prof['step_ms']:.2f} ms per env step "
             f"({prof['env_steps_per_s']:.0f} env steps/s)"]
    for k, v in prof["phases_ms_per_step"].items():
        lines.append(f"  {k:<20} {v:8.3f} ms  {100 * v / max(prof['step_ms'], 1e-12):5.1f}%")
    for row in prof["kernels"][:15]:
        lines.append(f"  kernel {row['kernel'][:48]:<48} {row['ms_per_step']:8.3f} ms x{row['calls'] // prof['steps']}")
    return "\n".join(lines)
