"""Train a tracking prior: one policy on every clip of a training set at once, with the per-clip job's observation,
action, termination and reward (`CleanConfig.env`), so that `clean` can start from it (`CleanConfig.init_policy`).

Every clip gets its reference (`env.reference.reference_for`, with a tail that holds the observation's future
frames), the references are laid end to end (`reference_set`), and rsl-rl's PPO trains on them through
`train.runner.train_policy`: RSI starts each world at a random valid frame of a random clip, and its episode ends at
that clip's end or where tracking fails. Checkpoints go under the run directory, so a run resumes where it
stopped. At the end every clip is played once from its first valid frame, deterministically, and whether it was
held to its end is written down (`prior.json`).
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path

import numpy as np
import torch

from ..atomic import write_text_atomic
from ..clip import Clip
from ..train.config import CleanConfig, check_values, config_to_dict, warp_device


def reach_frames(cfg: CleanConfig) -> int:
    """How many frames past its current one an episode reads: the observation's furthest future frame, and the PD
    base's next one."""
    return max(max(cfg.env.obs.future_offsets), 1)


def set_reference(clips: list[Clip], cfg: CleanConfig, device: str):
    """(the clips' references laid end to end, per clip its segment) with a tail past each clip's end long enough
    for the future frames an episode reads there. Each clip goes through the reference passes `cfg` turns on, as
    the per-clip job's does (`train.reference_passes`)."""
    from ..analysis.artifacts import analyze
    from ..env.reference import reference_for
    from ..train.reference_passes import reference_clip
    from .reference_set import concatenate_references

    env_cfg = copy.deepcopy(cfg.env)
    reach = reach_frames(cfg)
    env_cfg.termination.tail_s = max(env_cfg.termination.tail_s, (reach + 1) / env_cfg.sim.control_hz)
    refs = []
    for c in clips:
        before = analyze(c, device=device)
        target, _ = reference_clip(c, before, cfg, device)
        refs.append(reference_for(target, env_cfg, device, analysis=before if target is c else None))
    return concatenate_references(refs, [c.name for c in clips], reach)


def held_to_the_end(env, policy, segments: list[dict]) -> list[bool]:
    """Per clip, whether the policy played it from its first valid start frame to its end without losing
    tracking (deterministic actions; as many clips at once as the env has worlds)."""
    starts = env.start_frames.cpu()
    held: list[bool] = []
    n = env.num_worlds
    for first in range(0, len(segments), n):
        chunk = segments[first:first + n]
        frames = []
        for s in chunk:  # a clip's first frame RSI may start at (the first frame, unless it penetrates)
            own = starts[(starts >= s["first"]) & (starts <= s["last"])]
            frames.append(int(own.min()) if own.numel() else s["first"])
        worlds = torch.zeros(n, dtype=torch.bool, device=env.device)
        worlds[:len(chunk)] = True
        env.reset_at(worlds, torch.as_tensor(frames))
        steps = max(s["last"] - f for s, f in zip(chunk, frames))
        outcome = [None] * len(chunk)  # True: timed out at its clip's end, False: lost on the way
        obs = env.get_observations()
        with torch.inference_mode():
            for _ in range(steps):
                obs, _, dones, extras = env.step(policy(obs.to(env.device)))
                done, out = dones.bool().cpu(), extras["time_outs"].cpu()
                for k in range(len(chunk)):
                    if outcome[k] is None and done[k]:
                        outcome[k] = bool(out[k])
                if all(o is not None for o in outcome):
                    break
        held += [bool(o) for o in outcome]
    return held


def train_prior(clips: list[Clip], cfg: CleanConfig, run_dir: str | Path, resume: bool = False,
                quiet: bool = False) -> dict:
    """Train the prior on `clips` (one character each) under `cfg`'s budget; returns the summary written to
    `run_dir/prior.json`. The policy is `run_dir/checkpoints/latest.pt` (a `CleanConfig.init_policy`)."""
    from ..env.tracking_env import TrackingEnv
    from ..train.runner import train_policy

    check_values(cfg)
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    device = warp_device(cfg.device)
    t0 = time.monotonic()
    reference, segments = set_reference(clips, cfg, device)
    env = TrackingEnv(reference, cfg.env, device=device, seed=cfg.seed)
    setup_s = time.monotonic() - t0
    cfg = copy.deepcopy(cfg)
    cfg.eval_every_s = None  # a playback from frame 0 would run across the clips; the prior is checked per clip
    runner, progress = train_policy(env, cfg, run_dir, resume=resume, quiet=quiet)
    held = held_to_the_end(env, runner.get_inference_policy(device=env.device), segments)
    summary = {
        "clips": [{"name": c.name, "source": c.source, "frames": c.frames, "fps": c.fps,
                   "seconds": round(c.duration, 3), "held_whole": h} for c, h in zip(clips, held)],
        "held_whole_fraction": round(float(np.mean(held)), 4) if held else None,
        "iterations": progress["iterations"], "train_seconds": round(progress["train_seconds"], 1),
        "env_steps": progress["env_steps"], "mean_reward": progress.get("mean_reward"),
        "mean_episode_length": progress.get("mean_episode_length"), "setup_s": round(setup_s, 2),
        "reference_frames": reference.frames, "start_frames": int(reference.start_frames.numel()),
        "policy": str(Path("checkpoints") / "latest.pt"), "config": config_to_dict(cfg),
    }
    write_text_atomic(run_dir / "prior.json", json.dumps(summary, indent=1))
    return summary
