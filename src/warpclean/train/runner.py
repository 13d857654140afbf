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
import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import warp as wp

from ..atomic import atomic_path, write_text_atomic
from ..clip import Clip
from ..errors import InputError
from .config import CleanConfig, PPOCfg, config_to_dict
from .progress import ProgressBar


class NonFiniteTraining(RuntimeError):
    pass


class _GoalReached(Exception):
    """Raised from the iteration callback to leave the learning loop when an evaluation met `stop_when`."""


def rsl_rl_train_cfg(ppo: PPOCfg, obs_groups: dict | None = None) -> dict:
    """rsl-rl's runner dict from our typed PPO config."""
    dist = {"class_name": "GaussianDistribution", "init_std": ppo.init_std, "std_type": "log"}
    model = {"class_name": "MLPModel", "hidden_dims": list(ppo.hidden_dims), "activation": ppo.activation,
             "obs_normalization": True}
    return {
        "num_steps_per_env": ppo.num_steps_per_env,
        "save_interval": 10**9,  # we checkpoint ourselves (atomically, on a wall-clock interval)
        "obs_groups": obs_groups or {"actor": ["policy"], "critic": ["critic"]},
        "check_for_nan": True,
        "algorithm": {"class_name": "PPO", "num_learning_epochs": ppo.num_learning_epochs,
                      "num_mini_batches": ppo.num_mini_batches, "learning_rate": ppo.learning_rate,
                      "schedule": ppo.schedule, "desired_kl": ppo.desired_kl, "gamma": ppo.gamma, "lam": ppo.lam,
                      "clip_param": ppo.clip_param, "entropy_coef": ppo.entropy_coef,
                      "value_loss_coef": ppo.value_loss_coef, "max_grad_norm": ppo.max_grad_norm},
        "actor": {**model, "distribution_cfg": dist},
        "critic": dict(model),
    }


def _make_runner_class():
    from rsl_rl.runners import OnPolicyRunner

    class BudgetedRunner(OnPolicyRunner):
        """rsl-rl's OnPolicyRunner with a wall-clock budget, a progress callback and our own checkpoints.

        rsl-rl's `learn` runs a fixed number of iterations and saves on an iteration interval; a cleanup job needs
        "at most M minutes", a progress bar and atomic, time-based checkpoints. The loop body is rsl-rl's.
        """

        def learn_budget(self, max_iterations: int | None, deadline_s: float | None, on_iteration) -> None:
            obs = self.env.get_observations().to(self.device)
            self.alg.train_mode()
            if self.logger.writer is None:
                self.logger.init_logging_writer()
            start_it = self.current_learning_iteration
            it = start_it
            t_start = time.monotonic()
            while True:
                if max_iterations is not None and it >= max_iterations:
                    break
                if deadline_s is not None and time.monotonic() - t_start >= deadline_s:
                    break
                t0 = time.monotonic()
                with torch.inference_mode():
                    for _ in range(self.cfg["num_steps_per_env"]):
                        actions = self.alg.act(obs)
                        obs, rewards, dones, extras = self.env.step(actions.to(self.env.device))
                        if not (torch.isfinite(rewards).all() and torch.isfinite(obs["policy"]).all()):
                            raise NonFiniteTraining(f"non-finite observation or reward at iteration {it}")
                        obs, rewards, dones = obs.to(self.device), rewards.to(self.device), dones.to(self.device)
                        self.alg.process_env_step(obs, rewards, dones, extras)
                        self.logger.process_env_step(rewards, dones, extras, None)
                    collect_time = time.monotonic() - t0
                    t1 = time.monotonic()
                    self.alg.compute_returns(obs)
                loss_dict = self.alg.update()
                if not all(math.isfinite(float(v)) for v in loss_dict.values()):
                    raise NonFiniteTraining(f"non-finite loss at iteration {it}: {loss_dict}")
                learn_time = time.monotonic() - t1
                self.current_learning_iteration = it
                self.logger.log(it=it, start_it=start_it, total_it=max_iterations or it + 1,
                                collect_time=collect_time, learn_time=learn_time, loss_dict=loss_dict,
                                learning_rate=self.alg.learning_rate, action_std=self.alg.get_policy().output_std,
                                rnd_weight=None)
                it += 1
                self.current_learning_iteration = it
                on_iteration(it, collect_time, learn_time)
                obs = self.env.get_observations().to(self.device)  # on_iteration may have reset the worlds

    return BudgetedRunner


def _latest_checkpoint(run_dir: Path) -> Path | None:
    p = run_dir / "checkpoints" / "latest.pt"
    return p if p.exists() else None


def _save_checkpoint(runner, run_dir: Path, progress: dict) -> None:
    ck = run_dir / "checkpoints"
    ck.mkdir(parents=True, exist_ok=True)
    it = runner.current_learning_iteration
    for name in (f"model_{it:05d}.pt", "latest.pt"):
        with atomic_path(ck / name) as tmp:
            runner.save(str(tmp), infos={"progress": progress})
    write_text_atomic(run_dir / "progress.json", json.dumps(progress, indent=1))


def _actor_module(runner) -> torch.nn.Module:
    """The module holding the policy's weights (and observation normaliser): rsl-rl's actor or MAPPO's actors."""
    return runner.alg.actors if hasattr(runner.alg, "actors") else runner.alg.actor


def evaluation_score(evaluation: dict, steps: int) -> tuple:
    """Order of deterministic evaluations: more of the clip played before losing tracking, then a smaller
    `playback_score` where the caller gave one (the re-clean's distance to its checks), else a smaller mean relaxed
    joint error; the later one wins a tie (it has trained longer)."""
    played = steps if evaluation["lost_at_step"] is None else evaluation["lost_at_step"]
    error = evaluation.get("playback_score", evaluation["mean_relaxed_d"])
    return (played, -error, evaluation["train_seconds"])


def _load_init_policy(runner, path: str, device, fresh_learning_rate: float) -> None:
    """Start from a policy file: a shipped one (actor and critic with their normalisers, no optimiser state), a
    run's checkpoint (its optimiser state and learning rate too), or a MAPPO policy. A file for other networks or
    observations is an InputError.

    The optimiser matters for a warm start: a fresh Adam's first steps move every weight by about the learning rate
    whatever its gradient's size (m / sqrt(v) = +-1), enough to knock a trained policy off its clip; the previous
    run's moments keep the first updates as small as its last ones were. Without them (a shipped policy) the
    schedule starts at `fresh_learning_rate`."""
    try:
        loaded = torch.load(path, map_location=device, weights_only=False)
    except Exception as err:  # a truncated or foreign file: pickle, zip and torch raise many types
        raise InputError(path, f"not a readable policy file ({str(err).splitlines()[0] if str(err) else err!r})") \
            from None
    if not isinstance(loaded, dict) or not ({"actor_state_dict", "actors_state_dict"} & set(loaded)):
        raise InputError(path, "not a warpclean policy (no actor weights)")
    try:
        with_optimizer = "optimizer_state_dict" in loaded
        if "actors_state_dict" in loaded:
            runner.alg.load_state_dict(loaded, optimizer=with_optimizer)
        else:
            with_optimizer = with_optimizer and "critic_state_dict" in loaded
            runner.alg.load(loaded, {"actor": True, "critic": "critic_state_dict" in loaded,
                                     "optimizer": with_optimizer, "iteration": False}, strict=True)
    except (RuntimeError, KeyError, ValueError) as err:  # torch's size / missing-key / param-group mismatch
        first = str(err).strip().splitlines()
        raise InputError(path, "policy does not fit this run's networks or observations (PPO hidden_dims, "
                               f"activation, clip's characters): {first[1].strip() if len(first) > 1 else first[0]}"
                         ) from None
    if not with_optimizer:
        _set_learning_rate(runner.alg, fresh_learning_rate)


def _set_learning_rate(alg, learning_rate: float) -> None:
    """The algorithm's learning rate, where its adaptive schedule continues from, and its optimiser's."""
    alg.learning_rate = learning_rate
    for group in alg.optimizer.param_groups:
        group["lr"] = learning_rate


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
    _set_learning_rate(alg, learning_rate)
    try:
        runner.learn_budget(stop, budget_s, on_iteration)
    finally:
        for p in frozen:
            p.requires_grad_(True)
        _set_learning_rate(alg, saved_lr)
    return time.monotonic() - t0


def _actors(runner) -> list:
    """The actor modules in action order: MAPPO's one per character, or the one PPO actor for all of them."""
    return list(runner.alg.actors) if hasattr(runner.alg, "actors") else [runner.alg.get_policy()]


def clip_normalized_observations(runner, clip: float) -> int:
    """Clamp the output of every observation normaliser of the runner's actor(s) and critic to [-clip, clip] (a
    forward hook: the state dicts, and so checkpoints and policy files, stay as they are). Returns how many."""
    from rsl_rl.modules import EmpiricalNormalization

    def clamp(_module, _inputs, out):
        return out.clamp(-clip, clip)

    count = 0
    for name in ("actor", "actors", "critic"):
        module = getattr(runner.alg, name, None)
        for m in module.modules() if isinstance(module, torch.nn.Module) else ():
            if isinstance(m, EmpiricalNormalization):
                m.register_forward_hook(clamp)
                count += 1
    return count


def raise_action_std(actors: list, floor) -> None:
    """Raise each actor's Gaussian action std to at least `floor` [sum of the actors' action dims, in their order]
    where floor > 0; the other dims keep their std. For a warm start on a changed reference (a re-clean's keys):
    a trained policy's narrowed std explores the changed joints too little."""
    floor = torch.as_tensor(np.asarray(floor, dtype=np.float32))
    dims = [actor.distribution.output_dim for actor in actors]
    if floor.numel() != sum(dims):
        raise ValueError(f"action std floor has {floor.numel()} dims, the actors {sum(dims)}")
    for actor, part in zip(actors, floor.split(dims)):
        dist = actor.distribution
        param = dist.log_std_param if dist.std_type == "log" else dist.std_param
        part = part.to(param.device)
        raise_to = part > 0
        with torch.no_grad():
            target = torch.log(part.clamp_min(1e-12)) if dist.std_type == "log" else part
            param[raise_to] = torch.maximum(param[raise_to], target[raise_to])


def _load_init_actor(runner, path: str, device) -> None:
    """Replace the actor by a saved actor module (`best_actor.pt`: weights and observation normaliser)."""
    try:
        _actor_module(runner).load_state_dict(torch.load(path, map_location=device, weights_only=False))
    except Exception as err:  # unreadable, or for other networks
        raise InputError(path, f"actor weights do not load ({str(err).strip().splitlines()[0]})") from None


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
    else:  # one character, or --shared-policy: rsl-rl's PPO on the joint state and action of all characters
        Runner = _make_runner_class()
        with contextlib.redirect_stdout(log_file):
            runner = Runner(env, rsl_rl_train_cfg(cfg.ppo), log_dir=str(run_dir / "logs"), device=env.device)
    if cfg.ppo.observation_clip is not None:
        if clip_normalized_observations(runner, cfg.ppo.observation_clip) == 0:
            raise ValueError("ppo.observation_clip is set, but the actor and critic have no observation normaliser")
    progress = {"iterations": 0, "train_seconds": 0.0, "env_steps": 0}
    ck = _latest_checkpoint(run_dir) if resume else None
    if ck is not None:
        with contextlib.redirect_stdout(log_file):
            infos = runner.load(str(ck), map_location=env.device)
        progress = dict((infos or {}).get("progress", progress))
        runner.current_learning_iteration = progress["iterations"]
    elif cfg.init_policy:
        _load_init_policy(runner, cfg.init_policy, env.device, cfg.ppo.finetune_learning_rate)
        if cfg.init_actor:
            _load_init_actor(runner, cfg.init_actor, env.device)
        if action_std_floor is not None:
            raise_action_std(_actors(runner), action_std_floor)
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

    def evaluate() -> None:
        """Deterministic playback from frame 0 (or `playback_start`) on the env's one-world copy."""
        t_eval = time.monotonic()
        try:
            _evaluate()
        finally:  # the playbacks' and checks' share of a run's wall time (what a re-clean's wall ratio pays for)
            progress["evaluation_wall_s"] = round(progress.get("evaluation_wall_s", 0.0)
                                                  + time.monotonic() - t_eval, 3)

    def _evaluate() -> None:
        t_start = time.monotonic()
        policy = runner.get_inference_policy(device=env.device)
        player = env.playback_env()
        roll = rollout(player, policy, start=playback_start)
        roll["evaluation"] = len(progress.get("evaluations", []))  # its place in the run's evaluations
        if hasattr(runner.alg, "train_mode"):
            runner.alg.train_mode()
        lost = first_lost_frame(roll, threshold, 1.0, 1.0)  # in control steps
        roll["lost_at_step"] = lost  # for `stop_when`, which would scan for it again
        ev = {"train_seconds": round(progress["train_seconds"], 2), "iteration": progress["iterations"],
              "lost_at_step": lost, "max_relaxed_d": round(float(roll["max_relaxed_d"].max()), 4),
              "mean_relaxed_d": round(float(roll["max_relaxed_d"].mean()), 5)}
        if playback_score is not None:
            ev["playback_score"] = round(float(playback_score(roll)), 5)
        verdict = stop_when(roll) if stop_when is not None else False
        if isinstance(verdict, Mapping):  # the measurements behind the verdict, kept with the evaluation
            ev["goal_checks"] = dict(verdict)
            reached = bool(verdict.get("passed"))
        else:
            reached = bool(verdict)
        ev["eval_s"] = round(time.monotonic() - t_start, 3)  # its playback and checks, wall seconds
        if reached:
            ev["goal_reached"] = True
        progress.setdefault("evaluations", []).append(ev)
        if lost is None and progress.get("first_full_play_s") is None:
            progress["first_full_play_s"] = round(progress["train_seconds"], 2)
            progress["first_full_play_iteration"] = progress["iterations"]
        best = progress.get("best_evaluation")
        steps = env.reference.played_frames  # the clip's own frames, not the tail past its end
        if reached or best is None or evaluation_score(ev, steps) >= evaluation_score(best, steps):
            # the playback of a policy is deterministic: keeping the best one keeps its result (a fine-tune on few
            # worlds can wander off a good shipped policy before it improves on it)
            with atomic_path(run_dir / "best_actor.pt") as tmp:
                torch.save(_actor_module(runner).state_dict(), tmp)
            progress["best_evaluation"] = ev
            if on_best_playback is not None:
                on_best_playback(roll)
        if player is env:  # a one-world training env played back itself: its episode starts again at RSI
            env.reset(torch.ones(env.num_envs, dtype=torch.bool, device=env.device), random_start=True)
        if reached:
            progress["goal_reached"] = ev
            raise _GoalReached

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
            _save_checkpoint(runner, run_dir, progress)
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
    except _GoalReached:
        pass
    except NonFiniteTraining as err:
        bar.close()
        last = _latest_checkpoint(run_dir)
        raise InputError(run_dir, f"training stopped: {err}; last good checkpoint: {last or 'none'}") from None
    finally:
        log_file.flush()
    bar.close()
    last_evaluated = progress.get("evaluations", [{}])[-1].get("iteration")
    if cfg.eval_every_s is not None and last_evaluated != progress["iterations"]:
        try:
            evaluate()  # the final policy competes with the evaluated ones
        except _GoalReached:
            pass
    _save_checkpoint(runner, run_dir, progress)  # the policy as trained: what a resumed run continues from
    if cfg.eval_every_s is not None:
        # play back the best evaluated policy (the latest unless an earlier one played more of the clip)
        _actor_module(runner).load_state_dict(torch.load(run_dir / "best_actor.pt", map_location=env.device))
    log_file.close()
    progress["call_overhead_s"] = round(max(
        time.monotonic() - t_call - progress["runner_setup_s"] - (progress["train_seconds"] - call_train0)
        - (progress.get("evaluation_wall_s", 0.0) - call_eval0), 0.0), 3)
    # again, now with this call's overhead (the checkpoint above holds the one before; a resume reads neither)
    write_text_atomic(run_dir / "progress.json", json.dumps(progress, indent=1))
    return runner, progress


@dataclass
class PlaybackStart:
    """Where a playback starts instead of frame 0: an earlier playback's simulation state at control step `frame`
    (`TrackingEnv.world_state`), and what that playback recorded up to it (`before`: rollout's arrays, cut with
    `playback_prefix`), which the new playback's record keeps for those steps."""

    frame: int
    world_q: np.ndarray
    world_qd: np.ndarray
    before: dict


def playback_prefix(roll: dict, frame: int) -> dict:
    """rollout's arrays of `roll` over control steps 0..frame (physics samples 0..frame * substeps)."""
    out = {}
    per_step = None
    if "physics_body_pos_w" in roll:
        per_step = (len(roll["physics_body_pos_w"]) - 1) // max(len(roll["body_pos_w"]) - 1, 1)
    for key, value in roll.items():
        if key == "physics_hz":
            out[key] = value
        elif key.startswith("physics_"):
            out[key] = np.asarray(value)[:frame * per_step + 1]
        else:
            out[key] = np.asarray(value)[:frame + 1]
    return out


def rollout(env, policy, run_dir: Path | None = None, physics_rate: bool = False,
            start: PlaybackStart | None = None) -> dict:
    """Play the policy deterministically from frame 0 over the whole clip, never resetting; world 0 is recorded.

    Returns body positions/rotations per control step [K, M, B, ...], the max relaxed error per step and world 0's
    simulation state per step (`world_q`, `world_qd`: where a later playback may go on from). With `physics_rate`,
    also the bodies (and props) after every physics step, `physics_*` [(K - 1) * S + 1, ...] at `physics_hz`: what
    a clip at another rate than the control's is sampled from, so that each of its frames is a simulated state
    rather than an interpolation between control steps. With `start`, the playback goes on from its state at its
    frame, and the steps up to it are the record it brings (their relaxed error 0: a re-clean's reference there is
    that playback).
    """
    n = env.num_worlds
    env.rollout_mode = True
    env.reset(torch.ones(n, dtype=torch.bool, device=env.device), random_start=False, frame=0)
    term = env.cfg.termination
    if start is not None:
        env.put_world_state(start.frame, start.world_q, start.world_qd)
    elif float(env.reference.rho_host[:, 0].max()) > term.settle_above:
        env.settle_start(term.settle_control_steps)  # frame 0 interpenetrates: do not record that as the result
    steps = env.reference.played_frames  # the clip's frames: the tail past its end is only trained on
    m = env.num_characters
    nb = env.scene.character.body_count
    nprop = getattr(env, "num_props", 0)
    per_step = env.scene.cfg.substeps if physics_rate else 1  # body samples per control step
    samples = (steps - 1) * per_step + 1
    # Recorded on the device and copied to the host once at the end: a read per step would wait for the GPU at
    # every step, and a one-world step is short enough for that wait to count. float32, as the simulation's buffers
    # are: a 10-minute 60-fps capture's physics samples take 60 MB.
    dev = env.device
    body_pos, body_rot = wp.to_torch(env.body_pos)[:m], wp.to_torch(env.body_rot)[:m]
    pos = torch.zeros((samples, m, nb, 3), dtype=torch.float32, device=dev)
    rot = torch.zeros((samples, m, nb, 4), dtype=torch.float32, device=dev)
    if nprop:
        prop_pos_now, prop_rot_now = wp.to_torch(env.prop_pos)[0], wp.to_torch(env.prop_rot)[0]
    prop_pos = torch.zeros((samples, nprop, 3), dtype=torch.float32, device=dev)
    prop_rot = torch.zeros((samples, nprop, 4), dtype=torch.float32, device=dev)
    err = torch.zeros((steps, m), dtype=torch.float32, device=dev)
    q_now, qd_now = env.world_state_on_device()
    world_q = torch.zeros((steps,) + q_now.shape, dtype=q_now.dtype, device=dev)
    world_qd = torch.zeros((steps,) + qd_now.shape, dtype=qd_now.dtype, device=dev)
    sample = 0

    def record_bodies():
        nonlocal sample
        pos[sample] = body_pos
        rot[sample] = body_rot
        if nprop:
            prop_pos[sample] = prop_pos_now
            prop_rot[sample] = prop_rot_now
        sample += 1

    def record_state(k: int):
        q, qd = env.world_state_on_device()  # state_0 may be another buffer after an odd number of substeps
        world_q[k], world_qd[k] = q, qd

    first = 0 if start is None else start.frame
    if start is None:
        record_bodies()
        err[0] = env.max_relaxed_d[0]
    else:  # the steps before come from the playback it goes on from (its host arrays, copied in)
        b = start.before
        kept = first * per_step + 1
        src = "physics_" if physics_rate else ""
        pos[:kept] = torch.as_tensor(b[src + "body_pos_w"], dtype=torch.float32, device=dev)
        rot[:kept] = torch.as_tensor(b[src + "body_rot_w"], dtype=torch.float32, device=dev)
        if nprop:
            prop_pos[:kept] = torch.as_tensor(b[src + "prop_pos_w"], dtype=torch.float32, device=dev)
            prop_rot[:kept] = torch.as_tensor(b[src + "prop_rot_w"], dtype=torch.float32, device=dev)
        sample = kept
    record_state(first)
    obs = env.get_observations()
    with torch.inference_mode():
        for k in range(first + 1, steps):
            actions = policy(obs.to(env.device))
            if physics_rate:
                obs, _, _, _ = env.step(actions, after_substep=record_bodies)
            else:
                obs, _, _, _ = env.step(actions)
                record_bodies()
            err[k] = env.max_relaxed_d[0]
            record_state(k)
    env.rollout_mode = False
    pos, rot = pos.cpu().numpy(), rot.cpu().numpy()
    prop_pos, prop_rot = prop_pos.cpu().numpy(), prop_rot.cpu().numpy()
    world_q, world_qd = env.world_state_to_host(world_q.cpu().numpy(), world_qd.cpu().numpy())
    err = err.cpu().numpy().astype(np.float64)
    if start is not None:  # the steps before: the earlier playback's own record (world offset already taken off)
        world_q[:first], world_qd[:first] = start.before["world_q"][:first], start.before["world_qd"][:first]
    every = slice(None, None, per_step)  # the control steps' samples
    out = {"body_pos_w": pos[every].astype(np.float64), "body_rot_w": rot[every].astype(np.float64),
           "max_relaxed_d": err, "prop_pos_w": prop_pos[every].astype(np.float64),
           "prop_rot_w": prop_rot[every].astype(np.float64), "world_q": world_q, "world_qd": world_qd}
    if physics_rate:
        out.update(physics_body_pos_w=pos, physics_body_rot_w=rot, physics_prop_pos_w=prop_pos,
                   physics_prop_rot_w=prop_rot, physics_hz=np.float64(env.reference.fps * per_step))
    if run_dir is not None:
        save_rollout(out, run_dir)
    return out


def save_rollout(roll: dict, run_dir: Path) -> None:
    """The run directory's rollout.npz: the arrays `rollout` returns (an evaluation's "evaluation" and
    "lost_at_step" are not arrays and stay out)."""
    arrays = {k: v for k, v in roll.items() if isinstance(v, (np.ndarray, np.generic))}
    with atomic_path(run_dir / "rollout.npz") as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)


def refined_clip_from_rollout(clip: Clip, roll: dict, control_hz: float) -> Clip:
    """The simulated bodies as a clip at the input's fps and frame count (frames line up with the input).

    Local joint rotations come from the simulated body rotations (q_parent^-1 q_body), so the refined clip is what
    the simulator did, not the reference. The playback is resampled to the input's fps from the physics steps when
    the rollout recorded them (`rollout(physics_rate=True)`: a 60 or 120 fps clip gets a simulated state at every
    frame), else from the control steps; the last simulated pose is held for input frames past the last control
    step.
    """
    from ..env.reference_math import resample
    from ..quat import conj, continuous, mul

    if "physics_body_pos_w" in roll:
        rate, key = float(roll["physics_hz"]), "physics_"
    else:
        rate, key = control_hz, ""
    sim = clip.copy()
    sim.fps = rate
    for m, motion in enumerate(sim.characters):
        ch = motion.character
        pos = np.asarray(roll[key + "body_pos_w"][:, m], np.float64)
        rot = np.asarray(roll[key + "body_rot_w"][:, m], np.float64)
        local = np.empty_like(rot)
        local[:, 0] = (0.0, 0.0, 0.0, 1.0)
        for b in range(1, ch.body_count):
            local[:, b] = mul(conj(rot[:, ch.parents[b]]), rot[:, b])
        motion.root_pos_w, motion.root_rot_w, motion.joint_rot_b = pos[:, 0].copy(), rot[:, 0].copy(), continuous(local)
    for p, prop in enumerate(sim.props):  # what the simulated ball did
        prop.pos_w = np.array(roll[key + "prop_pos_w"][:, p], np.float64)
        prop.rot_w = continuous(np.asarray(roll[key + "prop_rot_w"][:, p], np.float64))
    out = resample(sim, clip.fps) if abs(rate - clip.fps) > 1e-9 else sim
    for prop in out.props:
        pad = clip.frames - prop.frames
        if pad > 0:
            prop.pos_w = np.concatenate([prop.pos_w, np.repeat(prop.pos_w[-1:], pad, 0)])
            prop.rot_w = np.concatenate([prop.rot_w, np.repeat(prop.rot_w[-1:], pad, 0)])
        prop.pos_w, prop.rot_w = prop.pos_w[:clip.frames], prop.rot_w[:clip.frames]
    for motion in out.characters:
        pad = clip.frames - motion.frames
        take = slice(0, clip.frames)
        if pad > 0:
            motion.root_pos_w = np.concatenate([motion.root_pos_w, np.repeat(motion.root_pos_w[-1:], pad, 0)])
            motion.root_rot_w = np.concatenate([motion.root_rot_w, np.repeat(motion.root_rot_w[-1:], pad, 0)])
            motion.joint_rot_b = np.concatenate([motion.joint_rot_b, np.repeat(motion.joint_rot_b[-1:], pad, 0)])
        motion.root_pos_w, motion.root_rot_w = motion.root_pos_w[take], motion.root_rot_w[take]
        motion.joint_rot_b = motion.joint_rot_b[take]
    out.fps = clip.fps
    out.meta = dict(clip.meta, refined_by="warpclean clean")
    out.meta.pop("resampled_from_fps", None)
    return out.validate()


def first_lost_frame(roll: dict, threshold: float, control_hz: float, fps: float) -> int | None:
    lost = np.flatnonzero((roll["max_relaxed_d"] > threshold).any(axis=1))
    return None if lost.size == 0 else int(round(lost[0] / control_hz * fps))


def eprint(*args):
    print(*args, file=sys.stderr, flush=True)


os.environ.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/warpclean/warp"))
