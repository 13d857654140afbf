"""rsl-rl's PPO runner under a budget: its config dict from our typed PPO config, and its learning loop run for at
most M minutes or K iterations with a callback per iteration (progress, evaluations, checkpoints). rsl-rl's own
`OnPolicyRunner.learn(num_learning_iterations)` takes neither a time budget nor a callback, so the loop body is
rsl-rl's, run here."""

from __future__ import annotations

import math
import time

import torch

from .config import PPOCfg


class NonFiniteTraining(RuntimeError):
    pass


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


def make_runner_class():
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
