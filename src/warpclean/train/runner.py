"""Train a tracking policy for one clip with rsl-rl, checkpoint and resume it, and play the clip back under physics.

Run directory layout:
  config.json        the full CleanConfig of the run
  progress.json      iterations and training seconds so far (what a resumed run continues from)
  checkpoints/       model_<it>.pt and latest.pt (rsl-rl's save format), written atomically
  logs/              TensorBoard events and rsl-rl's console log (train_log.txt)
  best_actor.pt      the actor(s) of the best deterministic evaluation so far (what the final playback uses)
  rollout.npz        the deterministic playback: body transforms per control step (and per physics step when the
                     clip's fps is not the control rate), relaxed errors
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import torch

from ..atomic import write_text_atomic
from ..errors import InputError
from . import checkpoints
from .budgeted import NonFiniteTraining, make_runner_class, rsl_rl_train_cfg
from .checkpoints import (actor_module, actors_of, clip_normalized_observations, latest_checkpoint, load_init_actor,
                          load_init_policy, raise_action_std, set_learning_rate)
from .config import CleanConfig, config_to_dict
from .evaluation import Evaluator, GoalReached
from .progress import ProgressBar
from .rollout import PlaybackStart


def _critic_warmup(runner, iterations: int, max_iterations: int | None, budget_s: float | None, on_iteration,
                   learning_rate: float) -> float:
    """Train the critic alone for `iterations` (the actor's weights frozen, its KL then 0 so the adaptive schedule
    holds `learning_rate`); the actor's learning rate is restored after. Returns the wall seconds it took."""
    alg, actor = runner.alg, runner.alg.get_policy()
    saved_lr, frozen = alg.learning_rate, [p for p in actor.parameters() if p.requires_grad]
    stop = runner.current_learning_iteration + iterations
    if max_iterations is not None:
        stop = min(stop, max_iterations)
    t0 = time.monotonic()
    for p in frozen:
        p.requires_grad_(False)
    set_learning_rate(alg, learning_rate)
    try:
        runner.learn_budget(stop, budget_s, on_iteration)
    finally:
        for p in frozen:
            p.requires_grad_(True)
        set_learning_rate(alg, saved_lr)
    return time.monotonic() - t0


def train_policy(env, cfg: CleanConfig, run_dir: Path, resume: bool = False, quiet: bool = False,
                 playback_score: Callable[[dict], float] | None = None, action_std_floor=None,
                 stop_when: Callable[[dict], bool | Mapping] | None = None,
                 playback_start: PlaybackStart | None = None,
                 on_best_playback: Callable[[dict], None] | None = None):
    """Train on `env` until the budget is spent; returns (runner, progress dict).

    playback_score: optional rollout -> error (lower is better) that ranks the evaluated policies instead of their
    mean relaxed error (among those that played as much of the clip).
    stop_when: optional rollout (with "evaluation", its index in `progress["evaluations"]`, a resumed run's
    earlier ones included) -> bool: training ends at the first evaluation whose playback meets it (the
    re-clean's checks: `warpclean reclean --until-pass`), and that evaluation's policy is the one played back
    (`progress["goal_reached"]` is the evaluation). It may return a mapping instead, its "passed" the verdict: the
    mapping is kept with the evaluation (`goal_checks`), so a run that passes late shows which check held it.
    action_std_floor: optional [num_actions] lowest std per action dimension (0: leave), applied to a policy loaded
    from `cfg.init_policy` (`raise_action_std`).
    playback_start: optional `PlaybackStart` the evaluations' playbacks go on from (`rollout`).
    on_best_playback: optional callback given the rollout of each evaluation of this call that becomes the best one
    (the policy `best_actor.pt` keeps): the playback is deterministic, so `clean` keeps it as the final playback
    instead of playing the same policy again."""
    t_call = time.monotonic()
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "logs").mkdir(exist_ok=True)
    torch.manual_seed(cfg.seed)
    log_file = open(run_dir / "logs" / "train_log.txt", "a")
    if env.num_characters > 1 and not cfg.shared_policy:
        from .mappo import MAPPORunner  # one actor per character, a central critic (the paper's MAPPO)

        runner = MAPPORunner(env, cfg.ppo, log_dir=str(run_dir / "logs"), device=env.device)
    else:  # one character, or shared_policy: rsl-rl's PPO on the joint state and action of all characters
        Runner = make_runner_class()
        with contextlib.redirect_stdout(log_file):
            runner = Runner(env, rsl_rl_train_cfg(cfg.ppo), log_dir=str(run_dir / "logs"), device=env.device)
    if cfg.ppo.observation_clip is not None:
        if clip_normalized_observations(runner, cfg.ppo.observation_clip) == 0:
            raise ValueError("ppo.observation_clip is set, but the actor and critic have no observation normaliser")
    progress = {"iterations": 0, "train_seconds": 0.0, "env_steps": 0}
    ck = latest_checkpoint(run_dir) if resume else None
    if ck is not None:
        with contextlib.redirect_stdout(log_file):
            infos = runner.load(str(ck), map_location=env.device)
        progress = dict((infos or {}).get("progress", progress))
        runner.current_learning_iteration = progress["iterations"]
    elif cfg.init_policy:
        load_init_policy(runner, cfg.init_policy, env.device, cfg.ppo.finetune_learning_rate)
        if cfg.init_actor:
            load_init_actor(runner, cfg.init_actor, env.device)
        if action_std_floor is not None:
            raise_action_std(actors_of(runner), action_std_floor)
    write_text_atomic(run_dir / "config.json", json.dumps(config_to_dict(cfg), indent=1))
    # this call's share of the wall beside training and evaluations (`clean`'s wall_phases_s)
    progress["runner_setup_s"] = round(time.monotonic() - t_call, 3)
    call_train0, call_eval0 = progress["train_seconds"], progress.get("evaluation_wall_s", 0.0)

    budget_s = None if cfg.max_minutes is None else max(cfg.max_minutes * 60.0 - progress["train_seconds"], 0.0)
    bar = ProgressBar(total_iterations=cfg.max_iterations, total_seconds=None if cfg.max_minutes is None
                      else cfg.max_minutes * 60.0, start_iteration=progress["iterations"],
                      start_seconds=progress["train_seconds"], enabled=not quiet)
    last_ck = last_eval = time.monotonic()
    steps_per_it = cfg.ppo.num_steps_per_env * env.num_envs
    threshold = cfg.env.termination.threshold

    evaluate = Evaluator(runner, env, run_dir, progress, threshold, playback_score, stop_when, playback_start,
                         on_best_playback)

    def on_iteration(it, collect_time, learn_time):
        nonlocal last_ck, last_eval
        progress["iterations"] = it
        progress["train_seconds"] += collect_time + learn_time
        progress["env_steps"] += steps_per_it
        lg = runner.logger
        rew = float(np.mean(lg.rewbuffer)) if len(lg.rewbuffer) else float("nan")
        ep_len = float(np.mean(lg.lenbuffer)) if len(lg.lenbuffer) else float("nan")
        progress["mean_reward"], progress["mean_episode_length"] = rew, ep_len
        bar.update(it, progress["train_seconds"], reward=rew, episode_length=ep_len,
                   steps_per_s=steps_per_it / max(collect_time + learn_time, 1e-9))
        if cfg.eval_every_s is not None and time.monotonic() - last_eval >= cfg.eval_every_s:
            evaluate()
            last_eval = time.monotonic()
        if time.monotonic() - last_ck >= cfg.checkpoint_every_s:
            checkpoints.save_checkpoint(runner, run_dir, progress)
            last_ck = time.monotonic()

    warmup = cfg.ppo.critic_warmup_iterations if cfg.init_policy and ck is None else 0
    try:
        if cfg.init_policy and ck is None and cfg.eval_every_s is not None:
            evaluate()  # the starting policy is a candidate too
            last_eval = time.monotonic()
        if progress.get("goal_reached") is None:  # a resumed run that had reached it does not train on
            with contextlib.redirect_stdout(log_file):
                if warmup > 0 and hasattr(runner.alg, "get_policy"):
                    spent = _critic_warmup(runner, warmup, cfg.max_iterations, budget_s, on_iteration,
                                           cfg.ppo.learning_rate)
                    budget_s = None if budget_s is None else max(budget_s - spent, 0.0)
                runner.learn_budget(cfg.max_iterations, budget_s, on_iteration)
    except GoalReached:
        pass
    except NonFiniteTraining as err:
        bar.close()
        last = latest_checkpoint(run_dir)
        raise InputError(run_dir, f"training stopped: {err}; last good checkpoint: {last or 'none'}") from None
    finally:
        log_file.flush()
    bar.close()
    last_evaluated = progress.get("evaluations", [{}])[-1].get("iteration")
    if cfg.eval_every_s is not None and last_evaluated != progress["iterations"]:
        try:
            evaluate()  # the final policy competes with the evaluated ones
        except GoalReached:
            pass
    checkpoints.save_checkpoint(runner, run_dir, progress)  # the policy as trained: what a resumed run continues from
    if cfg.eval_every_s is not None:
        # play back the best evaluated policy (the latest unless an earlier one played more of the clip)
        actor_module(runner).load_state_dict(torch.load(run_dir / "best_actor.pt", map_location=env.device))
    log_file.close()
    progress["call_overhead_s"] = round(max(
        time.monotonic() - t_call - progress["runner_setup_s"] - (progress["train_seconds"] - call_train0)
        - (progress.get("evaluation_wall_s", 0.0) - call_eval0), 0.0), 3)
    # again, now with this call's overhead (the checkpoint above holds the one before; a resume reads neither)
    write_text_atomic(run_dir / "progress.json", json.dumps(progress, indent=1))
    return runner, progress


os.environ.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/warpclean/warp"))
