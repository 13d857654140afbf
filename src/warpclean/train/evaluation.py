"""Evaluations during training: a deterministic playback of the current policy, scored, the best one's actor kept
(`best_actor.pt`), and the caller's goal checked (`stop_when`: the re-clean's checks)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path

import torch

from ..atomic import atomic_path
from .checkpoints import actor_module
from .rollout import PlaybackStart, first_lost_frame, rollout


class GoalReached(Exception):
    """Raised from the iteration callback to leave the learning loop when an evaluation met `stop_when`."""


class Evaluator:
    """Deterministic playback from frame 0 (or `playback_start`) on the env's one-world copy, recorded in
    `progress["evaluations"]`; see `runner.train_policy` for `playback_score`, `stop_when` and `on_best_playback`.
    Calling it raises GoalReached when the playback met `stop_when`."""

    def __init__(self, runner, env, run_dir: Path, progress: dict, threshold: float,
                 playback_score: Callable[[dict], float] | None = None,
                 stop_when: Callable[[dict], bool | Mapping] | None = None,
                 playback_start: PlaybackStart | None = None,
                 on_best_playback: Callable[[dict], None] | None = None):
        self.runner, self.env, self.run_dir, self.progress, self.threshold = runner, env, run_dir, progress, threshold
        self.playback_score, self.stop_when = playback_score, stop_when
        self.playback_start, self.on_best_playback = playback_start, on_best_playback

    def __call__(self) -> None:
        progress = self.progress
        t_eval = time.monotonic()
        try:
            self._evaluate()
        finally:  # the playbacks' and checks' share of a run's wall time (what a re-clean's wall ratio pays for)
            progress["evaluation_wall_s"] = round(progress.get("evaluation_wall_s", 0.0)
                                                  + time.monotonic() - t_eval, 3)

    def _evaluate(self) -> None:
        runner, env, run_dir, progress, threshold = self.runner, self.env, self.run_dir, self.progress, self.threshold
        playback_score, stop_when, playback_start = self.playback_score, self.stop_when, self.playback_start
        on_best_playback = self.on_best_playback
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
                torch.save(actor_module(runner).state_dict(), tmp)
            progress["best_evaluation"] = ev
            if on_best_playback is not None:
                on_best_playback(roll)
        if player is env:  # a one-world training env played back itself: its episode starts again at RSI
            env.reset(torch.ones(env.num_envs, dtype=torch.bool, device=env.device), random_start=True)
        if reached:
            progress["goal_reached"] = ev
            raise GoalReached


def evaluation_score(evaluation: dict, steps: int) -> tuple:
    """Order of deterministic evaluations: more of the clip played before losing tracking, then a smaller
    `playback_score` where the caller gave one (the re-clean's distance to its checks), else a smaller mean relaxed
    joint error; the later one wins a tie (it has trained longer)."""
    played = steps if evaluation["lost_at_step"] is None else evaluation["lost_at_step"]
    error = evaluation.get("playback_score", evaluation["mean_relaxed_d"])
    return (played, -error, evaluation["train_seconds"])
