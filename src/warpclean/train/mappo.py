"""MAPPO for M characters in one world: one actor per character, one central critic on the shared state.

rsl-rl has no multi-agent algorithm; this is ours, built on rsl-rl's pieces (`MLPModel` with its observation
normaliser and Gaussian distribution). The paper's rules:
- actor m sees its own state plus the other characters' body positions in its root frame (the env's per-agent obs);
- the critic sees s_shared = the concatenation of all agents' observations and predicts one value per agent
  (individual rewards);
- resets are synchronised (the env resets a world when any character fails);
- value bootstrapping: at such a reset, the characters that did not fail get r + gamma V(s_shared_{t+1}), with
  s_{t+1} the observation from before the automatic reset, and end their episode there; the failed ones get no
  bootstrap. A time-out at the clip's end bootstraps every character the same way.

Three things keep the critic from running away (measured on the duo, CPU: without them the value loss
grew from 2 to 10^3-10^4 over 1100 iterations, the entropy rose and the playback fell back from frame 68 to 30):
- s_{t+1} of a synchronised reset holds a character that just failed, a state the critic is never trained on;
  its value there is an extrapolation that the bootstrap feeds back into the targets. The rewards are bounded
  (every term w exp(-k e) >= 0), so the bootstrapped value is clamped to [0, max_step_reward / (1 - gamma)].
- gradients are clipped per network (each actor, the critic), as rsl-rl clips its actor and critic: a large value
  loss must not rescale the actors' steps (by another factor every minibatch).
- each actor's objective is its own surrogate minus entropy_coef times its own entropy (the single-agent PPO's
  balance); averaging the surrogates over agents but summing the entropies made the bonus M times stronger.
"""

from __future__ import annotations

import collections
import math

import torch
from tensordict import TensorDict


def _split(obs: torch.Tensor, m: int) -> TensorDict:
    """[N, M*D] -> TensorDict with one group per agent and the shared (concatenated) group."""
    n = obs.shape[0]
    per = obs.view(n, m, -1)
    groups = {f"agent{i}": per[:, i] for i in range(m)}
    groups["shared"] = obs
    return TensorDict(groups, batch_size=[n])


class _Stats:
    """What the progress bar reads (the same fields rsl-rl's Logger has)."""

    def __init__(self, num_envs: int, m: int, device):
        self.rewbuffer = collections.deque(maxlen=100)
        self.lenbuffer = collections.deque(maxlen=100)
        self.cur_reward = torch.zeros(num_envs, m, device=device)
        self.cur_len = torch.zeros(num_envs, device=device)
        self.writer = None

    def step(self, rewards: torch.Tensor, dones: torch.Tensor) -> None:
        self.cur_reward += rewards
        self.cur_len += 1
        ended = dones.nonzero(as_tuple=False).flatten()
        if ended.numel():
            self.rewbuffer.extend(self.cur_reward[ended].sum(dim=1).tolist())
            self.lenbuffer.extend(self.cur_len[ended].tolist())
            self.cur_reward[ended] = 0
            self.cur_len[ended] = 0


class MAPPO:
    """The algorithm: actors, central critic, rollout buffer, GAE with the paper's bootstrapping, PPO update."""

    def __init__(self, num_agents: int, obs_dim: int, act_dim: int, num_envs: int, num_steps: int, ppo_cfg,
                 device: str, max_return: float | None = None):
        """max_return: the largest value a return can take (the env's max_step_reward / (1 - gamma)); bootstrapped
        values are clamped to [0, max_return]. None: not clamped."""
        from rsl_rl.models import MLPModel

        self.m, self.obs_dim, self.act_dim, self.n, self.t = num_agents, obs_dim, act_dim, num_envs, num_steps
        self.cfg, self.device, self.max_return = ppo_cfg, device, max_return
        example = _split(torch.zeros(num_envs, num_agents * obs_dim, device=device), num_agents)
        dist = {"class_name": "GaussianDistribution", "init_std": ppo_cfg.init_std, "std_type": "log"}
        common = {"hidden_dims": list(ppo_cfg.hidden_dims), "activation": ppo_cfg.activation, "obs_normalization": True}
        groups = {f"actor{i}": [f"agent{i}"] for i in range(num_agents)} | {"critic": ["shared"]}
        self.actors = torch.nn.ModuleList(
            [MLPModel(example, groups, f"actor{i}", act_dim, distribution_cfg=dist, **common)
             for i in range(num_agents)]
        ).to(device)
        self.critic = MLPModel(example, groups, "critic", num_agents, **common).to(device)
        self.learning_rate = ppo_cfg.learning_rate
        self.optimizer = torch.optim.Adam(list(self.actors.parameters()) + list(self.critic.parameters()),
                                          lr=self.learning_rate)
        z = lambda *s: torch.zeros(*s, device=device)  # noqa: E731
        self.obs = z(num_steps, num_envs, num_agents * obs_dim)
        self.actions = z(num_steps, num_envs, num_agents, act_dim)
        self.logp = z(num_steps, num_envs, num_agents)
        self.mu = z(num_steps, num_envs, num_agents, act_dim)
        self.sigma = z(num_steps, num_envs, num_agents, act_dim)
        self.values = z(num_steps, num_envs, num_agents)
        self.rewards = z(num_steps, num_envs, num_agents)
        self.dones = z(num_steps, num_envs)
        self.step_i = 0

    # -------------------------------------------------------------- acting
    @torch.no_grad()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """Sample actions [N, M*A] for the observations [N, M*D]; remember what PPO needs."""
        td = _split(obs, self.m)
        acts, logps, mus, sigmas = [], [], [], []
        for actor in self.actors:
            a = actor(td, stochastic_output=True)
            acts.append(a)
            logps.append(actor.get_output_log_prob(a))
            mus.append(actor.distribution.mean)
            sigmas.append(actor.distribution.std)
        values = self.critic(td)
        k = self.step_i
        self.obs[k] = obs
        self.actions[k] = torch.stack(acts, dim=1)
        self.logp[k] = torch.stack(logps, dim=1)
        self.mu[k] = torch.stack(mus, dim=1)
        self.sigma[k] = torch.stack(sigmas, dim=1)
        self.values[k] = values
        return self.actions[k].reshape(self.n, -1)

    @torch.no_grad()
    def process_env_step(self, obs: torch.Tensor, rewards_agent: torch.Tensor, dones: torch.Tensor,
                         extras: dict) -> None:
        """Store the step; bootstrap the agents whose episode ended without their own failure."""
        rewards = rewards_agent.clone()
        dones = dones.to(torch.bool)
        if dones.any():
            failed = extras["terminated_agents"].to(torch.bool)  # [N, M]
            boot = dones[:, None] & ~failed  # survivors of a synchronised reset, and every agent at a time-out
            if boot.any():
                v_next = self.critic(_split(extras["final_observations"], self.m))
                if self.max_return is not None:
                    v_next = v_next.clamp(0.0, self.max_return)
                rewards += self.cfg.gamma * v_next * boot
        k = self.step_i
        self.rewards[k] = rewards
        self.dones[k] = dones.float()
        for actor in self.actors:
            actor.update_normalization(_split(obs, self.m))
        self.critic.update_normalization(_split(obs, self.m))
        self.step_i += 1

    # -------------------------------------------------------------- learning
    def compute_returns(self, last_obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE(lambda) per agent; an ended episode (dones) stops the recursion (its bootstrap is in the reward)."""
        with torch.no_grad():
            last_values = self.critic(_split(last_obs, self.m))
        gamma, lam = self.cfg.gamma, self.cfg.lam
        adv = torch.zeros_like(self.rewards)
        gae = torch.zeros(self.n, self.m, device=self.device)
        for k in reversed(range(self.t)):
            next_values = last_values if k == self.t - 1 else self.values[k + 1]
            not_done = (1.0 - self.dones[k])[:, None]
            delta = self.rewards[k] + gamma * next_values * not_done - self.values[k]
            gae = delta + gamma * lam * not_done * gae
            adv[k] = gae
        return adv, adv + self.values

    def update(self, last_obs: torch.Tensor) -> dict:
        adv, returns = self.compute_returns(last_obs)
        adv = (adv - adv.mean(dim=(0, 1))) / (adv.std(dim=(0, 1)) + 1e-8)  # per agent
        batch = self.t * self.n
        flat = lambda x: x.reshape(batch, *x.shape[2:])  # noqa: E731
        obs, actions, logp_old, values_old = flat(self.obs), flat(self.actions), flat(self.logp), flat(self.values)
        mu_old, sigma_old, adv, returns = flat(self.mu), flat(self.sigma), flat(adv), flat(returns)
        mb = max(batch // self.cfg.num_mini_batches, 1)
        clip = self.cfg.clip_param
        sums = collections.Counter()
        count = 0
        for _ in range(self.cfg.num_learning_epochs):
            perm = torch.randperm(batch, device=self.device)
            for start in range(0, batch, mb):
                idx = perm[start:start + mb]
                td = _split(obs[idx], self.m)
                surrogate, entropy, kls = 0.0, 0.0, []
                for i, actor in enumerate(self.actors):
                    actor(td, stochastic_output=True)
                    logp = actor.get_output_log_prob(actions[idx, i])
                    ratio = torch.exp(logp - logp_old[idx, i])
                    s1 = -adv[idx, i] * ratio
                    s2 = -adv[idx, i] * torch.clamp(ratio, 1.0 - clip, 1.0 + clip)
                    surrogate = surrogate + torch.max(s1, s2).mean()
                    entropy = entropy + actor.output_entropy.mean()
                    with torch.no_grad():
                        mu, sigma = actor.distribution.mean, actor.distribution.std
                        so, mo = sigma_old[idx, i], mu_old[idx, i]
                        kl = (torch.log(sigma / so) + (so**2 + (mo - mu) ** 2) / (2.0 * sigma**2) - 0.5).sum(-1)
                        kls.append(kl.mean())
                values = self.critic(td)
                v_clipped = values_old[idx] + (values - values_old[idx]).clamp(-clip, clip)
                value_loss = torch.max((values - returns[idx]).pow(2), (v_clipped - returns[idx]).pow(2)).mean()
                # per actor: its surrogate - entropy_coef * its entropy (separate weights, so a sum of the agents')
                loss = surrogate + self.cfg.value_loss_coef * value_loss - self.cfg.entropy_coef * entropy
                kl_mean = float(torch.stack(kls).mean())
                if self.cfg.schedule == "adaptive":
                    if kl_mean > 2.0 * self.cfg.desired_kl:
                        self.learning_rate = max(1e-5, self.learning_rate / 1.5)
                    elif 0.0 < kl_mean < 0.5 * self.cfg.desired_kl:
                        self.learning_rate = min(1e-2, self.learning_rate * 1.5)
                    for g in self.optimizer.param_groups:
                        g["lr"] = self.learning_rate
                self.optimizer.zero_grad()
                loss.backward()
                for net in (*self.actors, self.critic):
                    torch.nn.utils.clip_grad_norm_(net.parameters(), self.cfg.max_grad_norm)
                self.optimizer.step()
                sums["value"] += value_loss.item()
                sums["surrogate"] += surrogate.item() / self.m
                sums["entropy"] += entropy.item() / self.m
                sums["kl"] += kl_mean
                count += 1
        self.step_i = 0
        return {k: v / max(count, 1) for k, v in sums.items()}

    def state_dict(self) -> dict:
        return {"actors_state_dict": self.actors.state_dict(), "critic_state_dict": self.critic.state_dict(),
                "optimizer_state_dict": self.optimizer.state_dict(), "learning_rate": self.learning_rate}

    def load_state_dict(self, d: dict, optimizer: bool = True) -> None:
        self.actors.load_state_dict(d["actors_state_dict"])
        self.critic.load_state_dict(d["critic_state_dict"])
        if optimizer and "optimizer_state_dict" in d:
            self.optimizer.load_state_dict(d["optimizer_state_dict"])
            self.learning_rate = d.get("learning_rate", self.learning_rate)

    def inference_policy(self):
        """Deterministic actions [N, M*A] from the env's TensorDict observations (the actors' means)."""
        actors, m = self.actors, self.m

        def policy(obs_td) -> torch.Tensor:
            obs = obs_td["policy"] if isinstance(obs_td, TensorDict) else obs_td
            td = _split(obs, m)
            with torch.inference_mode():
                return torch.cat([actor(td, stochastic_output=False) for actor in actors], dim=1)

        return policy


class MAPPORunner:
    """The same interface as the single-agent BudgetedRunner (train_policy drives either)."""

    def __init__(self, env, ppo_cfg, log_dir: str | None, device: str):
        self.env, self.device = env, device
        self.cfg = {"num_steps_per_env": ppo_cfg.num_steps_per_env}
        self.alg = MAPPO(env.num_characters, env.obs_dim_per_agent, env.num_actions_per_agent, env.num_envs,
                         ppo_cfg.num_steps_per_env, ppo_cfg, device,
                         max_return=env.max_step_reward / (1.0 - ppo_cfg.gamma))
        self.logger = _Stats(env.num_envs, env.num_characters, device)
        self.log_dir = log_dir
        self.writer = None
        self.current_learning_iteration = 0

    def learn_budget(self, max_iterations, deadline_s, on_iteration) -> None:
        import time

        from .budgeted import NonFiniteTraining

        if self.log_dir is not None and self.writer is None:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir=self.log_dir, flush_secs=10)
        env, alg = self.env, self.alg
        obs = env.get_observations()["policy"]
        it = self.current_learning_iteration
        t_start = time.monotonic()
        while (max_iterations is None or it < max_iterations) and (
                deadline_s is None or time.monotonic() - t_start < deadline_s):
            t0 = time.monotonic()
            for _ in range(alg.t):
                with torch.no_grad():
                    actions = alg.act(obs)
                obs_td, _, dones, extras = env.step(actions)
                obs = obs_td["policy"]
                rewards_agent = env.rewards_agent.clone()
                if not (torch.isfinite(obs).all() and torch.isfinite(rewards_agent).all()):
                    raise NonFiniteTraining(f"non-finite observation or reward at iteration {it}")
                alg.process_env_step(obs, rewards_agent, dones, extras)
                self.logger.step(rewards_agent, dones.to(torch.bool))
            collect = time.monotonic() - t0
            t1 = time.monotonic()
            losses = alg.update(obs)
            if not all(math.isfinite(v) for v in losses.values()):
                raise NonFiniteTraining(f"non-finite loss at iteration {it}: {losses}")
            learn = time.monotonic() - t1
            if self.writer is not None:
                for k, v in losses.items():
                    self.writer.add_scalar(f"Loss/{k}", v, it)
                self.writer.add_scalar("Loss/learning_rate", alg.learning_rate, it)
                if self.logger.rewbuffer:
                    self.writer.add_scalar("Train/mean_reward",
                                           sum(self.logger.rewbuffer) / len(self.logger.rewbuffer), it)
                    self.writer.add_scalar("Train/mean_episode_length",
                                           sum(self.logger.lenbuffer) / len(self.logger.lenbuffer), it)
            it += 1
            self.current_learning_iteration = it
            on_iteration(it, collect, learn)
            obs = env.get_observations()["policy"]

    def save(self, path: str, infos: dict | None = None) -> None:
        torch.save({**self.alg.state_dict(), "iter": self.current_learning_iteration, "infos": infos}, path)

    def load(self, path: str, map_location=None) -> dict | None:
        d = torch.load(path, map_location=map_location, weights_only=False)
        self.alg.load_state_dict(d)
        self.current_learning_iteration = d.get("iter", 0)
        return d.get("infos")

    def get_inference_policy(self, device=None):
        return self.alg.inference_policy()

    def train_mode(self) -> None:
        pass
