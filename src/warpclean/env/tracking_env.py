"""The tracking VecEnv: N worlds x M characters imitate a reference clip under physics (rsl-rl's VecEnv API).

One control step: policy action -> PD targets (hybrid SLERP base + residual, `kernels.tracking.pd_targets`) ->
cfg.sim.substeps physics steps -> reward and adaptive termination -> reset of finished worlds at reference states
(RSI) -> observations. Every per-agent quantity is computed by Warp kernels on the device and reaches torch through
`wp.to_torch` views (no copies). Agents are world-major: a = world * M + m; for M = 1 an agent is a world.
"""

# Over 400 lines: rsl-rl's VecEnv is one class, and its step, reset, observation and playback copy share the
# env's device buffers (the kernels they launch live in kernels/).

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import newton
import numpy as np
import torch
import warp as wp
from tensordict import TensorDict

from ..kernels import agents as agent_kernels
from ..kernels import contact_reward as contact_kernels
from ..kernels import end_effector as end_effector_kernels
from ..kernels import prop_tracking as prop_kernels
from ..kernels import tracking as tk
from .adaptive_start import AdaptiveStart
from .config import TrackingEnvCfg
from .layout import JointLayout
from .reference import Reference
from .scene import Scene, build_scene, world_spacing_for

try:  # rsl-rl is the training dependency; the env also runs without it (rollouts, tests)
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object


class TrackingEnv(VecEnv):
    def __init__(self, reference: Reference, cfg: TrackingEnvCfg, device: str = "cpu", seed: int = 0,
                 scene: Scene | None = None, starts_of: TrackingEnv | None = None):
        """starts_of: optional other env of the same reference whose start poses (its penetrating frames settled)
        this one takes as they are instead of settling them again (`playback_env`)."""
        t_build = time.monotonic()
        self.cfg = cfg
        self.reference = reference
        self.wp_device = wp.get_device(device)
        self.device = "cuda:0" if self.wp_device.is_cuda and device == "cuda" else str(device)
        self.num_characters = m = reference.num_characters
        self.num_worlds = self.num_envs = n = cfg.num_envs
        self.num_agents = a = n * m
        self.num_props = reference.num_props
        self.scene = scene or build_scene(n, m, cfg.sim, device=str(self.wp_device), props=reference.props,
                                          asset_path=reference.asset,
                                          world_spacing=world_spacing_for(reference.extent_xy()))
        # where a build's wall time goes (a re-clean's fixed cost): the Newton scene and solver, the step's CUDA graph,
        # the settling of penetrating start frames, the rest (buffers, the first reset)
        self.build_s = {"scene": time.monotonic() - t_build}
        self.layout = JointLayout.from_character(self.scene.character).to_device(self.wp_device)
        q = self.layout.num_coords
        self.q_dim = q
        self.num_actions_per_agent = q + 1
        self.num_actions = m * (q + 1)  # rsl-rl's view: one policy acting for the M characters (MAPPO splits it)
        self.own_obs_dim = tk.observation_dim(self.scene.character.body_count, q, len(cfg.obs.future_offsets))
        # with several characters, each agent also sees the others' body positions in its root frame
        self.others_obs_dim = (m - 1) * 3 * self.scene.character.body_count
        # and, with props, each prop's position, velocity and recorded next position in its root frame
        self.obs_dim_per_agent = self.own_obs_dim + self.others_obs_dim + 9 * self.num_props
        self.max_episode_length = reference.frames - 1
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        nb = self.scene.character.body_count
        dev = self.wp_device

        def z(shape, dtype=float):
            return wp.zeros(shape, dtype=dtype, device=dev)

        # agent-major buffers
        self.body_pos, self.body_rot = z((a, nb), wp.vec3), z((a, nb), wp.quat)
        self.body_lin_vel, self.body_ang_vel = z((a, nb), wp.vec3), z((a, nb), wp.vec3)
        self.q, self.qd = z((a, q)), z((a, q))
        self.target_q, self.alpha, self.tau = z((a, q)), z(a), z((a, q))
        self.obs_wp = z((a, self.obs_dim_per_agent))
        self.reward_wp, self.terminated_wp = z(a), z(a, wp.int32)
        self.terms_wp, self.max_relaxed_d_wp = z((a, 5)), z(a)
        self.frame_wp = z(a, wp.int32)
        self.ref_q_next = z((a, q))
        self.parents = wp.array(self.scene.character.parents, dtype=wp.int32, device=dev)
        self.reward_params = tk.reward_params(cfg.reward, cfg.termination, self.scene.character.total_mass)
        self.ref_index_wp = wp.array(np.tile(np.arange(m, dtype=np.int32), n), dtype=wp.int32, device=dev)
        self.reset_world_wp = z(n, wp.int32)
        self.reset_q_wp, self.reset_qd_wp = z((a, 7 + q)), z((a, 6 + q))
        self.articulation_mask = wp.zeros(self.scene.model.articulation_count, dtype=bool, device=dev)
        self.articulations_per_world = self.scene.model.articulation_count // n
        p = max(self.num_props, 1)
        self.prop_pos, self.prop_rot, self.prop_vel = z((n, p), wp.vec3), z((n, p), wp.quat), z((n, p), wp.vec3)
        self.prop_term_wp = z(a)
        self.foot_slip_term_wp, self.action_rate_term_wp, self.end_effector_term_wp = z(a), z(a), z(a)
        self.prev_actions_wp, self.has_prev_action_wp = z((a, q + 1)), z(a, wp.int32)
        self.prev_target_wp = z((a, q))  # the last PD targets, for `ActionCfg.target_lowpass`
        self._feet = _FootShapes(self.scene.character, dev)
        ch = self.scene.character
        self.effector_body = wp.array(np.array([ch.body_index(b) for b in ch.foot_bodies + ch.hand_bodies], np.int32),
                                      dtype=wp.int32, device=dev)
        self.future_offsets = wp.array(np.asarray(cfg.obs.future_offsets, np.int32), dtype=wp.int32, device=dev)
        # torch views (shared memory)
        self.obs = wp.to_torch(self.obs_wp).view(n, m * self.obs_dim_per_agent)
        self.rewards_agent = wp.to_torch(self.reward_wp).view(n, m)
        self.terminated_agent = wp.to_torch(self.terminated_wp).view(n, m)
        self.frame = wp.to_torch(self.frame_wp).view(n, m)
        self.reset_world = wp.to_torch(self.reset_world_wp)
        self.terms = wp.to_torch(self.terms_wp).view(n, m, 5)
        self.max_relaxed_d = wp.to_torch(self.max_relaxed_d_wp).view(n, m)
        self.alpha_t = wp.to_torch(self.alpha).view(n, m)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self.device)
        # the frame each world's episode times out at: the reference's last, or its start clip's (`episode_last`)
        self.last_frame = torch.full((n,), reference.frames - 1, dtype=torch.long, device=self.device)
        self.episode_last = (None if reference.episode_last is None
                             else reference.episode_last.to(device=self.device, dtype=torch.long))
        self.start_frames = reference.start_frames.to(self.device)
        self.start_prob = None if reference.start_prob is None else reference.start_prob.to(self.device)
        self.start_q = reference.q  # the joint coordinates resets put a character at: the reference's, or resolved
        self.rollout_mode = False  # True: no resets and no termination-driven dones (the deterministic rollout)

        self._playback: TrackingEnv | None = None
        t = time.monotonic()
        self.scene.capture()
        self.build_s["capture"] = time.monotonic() - t
        t = time.monotonic()
        if starts_of is not None:
            self.start_q, self.start_frames = starts_of.start_q, starts_of.start_frames
            # the settled poses' torch memory, which the Warp view `start_q` does not own
            self._start_q_torch = getattr(starts_of, "_start_q_torch", None)
        elif cfg.start.resolve_penetrating and reference.resolvable_frames.numel() and self.start_prob is None:
            self._resolve_start_frames(reference.resolvable_frames.to(self.device))
        self.adaptive_start = (AdaptiveStart(cfg.start, reference.frames, reference.fps, self.start_frames,
                                             self.start_prob, self.device) if cfg.start.adaptive else None)
        wp.synchronize_device(self.wp_device)  # the settling's physics is queued on a GPU
        self.build_s["settle"] = time.monotonic() - t
        self.reset(torch.ones(n, dtype=torch.bool, device=self.device), random_start=True)
        wp.synchronize_device(self.wp_device)
        self.build_s["rest"] = time.monotonic() - t_build - sum(self.build_s.values())
        self.build_s = {k: round(v, 3) for k, v in self.build_s.items()}

    # ---------------------------------------------------------------- rsl-rl VecEnv API
    @property
    def max_step_reward(self) -> float:
        """The most one control step can pay one character: every term is w * exp(-k e) <= w (the object term only
        with props), times the largest frame weight (keyed frames). Bounds the return, 0 <= G <= this / (1 - gamma)."""
        # every w_* of RewardCfg weighs one such term (a term added later counts without a change here)
        rc = self.cfg.reward
        w = sum(getattr(rc, f.name) for f in dataclasses.fields(rc)
                if f.name.startswith("w_") and (f.name != "w_object" or self.num_props))
        fw = self.reference.frame_weight
        return float(w) * (1.0 if fw is None else max(float(fw.max()), 1.0))

    def get_observations(self) -> TensorDict:
        # A copy: self.obs is a view of the Warp buffer the next step overwrites in place, and rsl-rl keeps the
        # TensorDict of step t until it stores the transition after step t+1 has run.
        obs = self.obs.clone()
        return TensorDict({"policy": obs, "critic": obs}, batch_size=[self.num_worlds])

    def step(self, actions: torch.Tensor, after_substep: Callable[[], None] | None = None):
        """rsl-rl's VecEnv step. `after_substep`, when given, is called after every physics step with the body
        buffers (`body_pos`, `body_rot`, `prop_pos`, ...) gathered from that step's state."""
        actions_wp = wp.from_torch(actions.detach().reshape(self.num_agents, self.num_actions_per_agent).contiguous()
                                   .to(torch.float32))
        self._apply_actions(actions_wp)
        if after_substep is None:
            self.scene.simulate()
        else:
            def gathered():
                self._gather()
                after_substep()

            self.scene.simulate(gathered)
        self.frame += 1
        self.episode_length_buf += 1
        self._gather()
        self._reward_and_termination(actions_wp)
        rewards = self.rewards_agent.sum(dim=1) if self.num_characters > 1 else self.rewards_agent[:, 0].clone()
        terminated = self.terminated_agent.any(dim=1)  # synchronized: any character failing ends the world
        if not self.rollout_mode:
            # a world whose simulation blew up (MuJoCo C resets such a world itself, mujoco-warp does not) ends like
            # a fall, with no reward, instead of stopping the training of all the others on its NaN
            blown = ~torch.isfinite(rewards)
            rewards = torch.where(blown, torch.zeros_like(rewards), rewards)
            terminated = terminated | blown
        time_out = (self.frame >= self.last_frame[:, None]).any(dim=1)
        if self.rollout_mode:
            terminated = torch.zeros_like(terminated)
            time_out = torch.zeros_like(time_out)
        dones = terminated | time_out
        if self.adaptive_start is not None and not self.rollout_mode:
            self.adaptive_start.record(self.frame[terminated, 0])
        extras = {
            "time_outs": time_out & ~terminated,
            "log": {} if self.rollout_mode else {  # training's logged means; a playback reads none of them
                "/reward/pose": self.terms[..., 0].mean(), "/reward/vel": self.terms[..., 1].mean(),
                "/reward/pos": self.terms[..., 2].mean(), "/reward/root": self.terms[..., 3].mean(),
                "/reward/energy": self.terms[..., 4].mean(), "/track/max_relaxed_d": self.max_relaxed_d.mean(),
                "/track/alpha": self.alpha_t.mean(), "/track/terminated": terminated.float().mean(),
                "/track/blown_up": blown.float().mean(),
                "/reward/foot_slip": wp.to_torch(self.foot_slip_term_wp).mean(),
                "/reward/action_rate": wp.to_torch(self.action_rate_term_wp).mean(),
                "/reward/end_effector": wp.to_torch(self.end_effector_term_wp).mean(),
                **({"/reward/object": wp.to_torch(self.prop_term_wp).mean()} if self.num_props else {}),
            },
            "terminated_agents": self.terminated_agent.clone(),
        }
        self._observe()
        if not self.rollout_mode:  # a playback never resets
            # one read from the device for both (each waits for the GPU)
            any_done, any_blown = torch.stack([dones.any(), blown.any()]).tolist()
            if any_blown:  # the blown worlds' observations, and the solver state they would carry on with
                self.obs.nan_to_num_(0.0, 0.0, 0.0)
                self.scene.clear_solver_buffers(blown)
            if any_done:
                # s_{t+1} of the worlds about to be reset, for value bootstrapping (MAPPO's survivors, time-outs)
                extras["final_observations"] = self.obs.clone()
                self.reset(dones, random_start=True)
        return self.get_observations(), rewards, dones.to(torch.long), extras

    # ---------------------------------------------------------------- internals
    def reset(self, worlds: torch.Tensor, random_start: bool = True, frame: int = 0) -> None:
        """Put the flagged worlds at a reference state: a random valid frame (RSI), or `frame`."""
        count = int(worlds.sum())
        if count:
            if random_start:
                # weighted RSI where episodes fail (adaptive) or in the lead-up to keys (re-clean), else uniform
                prob = self.adaptive_start.probabilities() if self.adaptive_start is not None else self.start_prob
                pick = (torch.multinomial(prob.float(), count, replacement=True, generator=self.generator)
                        if prob is not None else
                        torch.randint(0, self.start_frames.numel(), (count,), device=self.device,
                                      generator=self.generator))
                starts = self.start_frames[pick].to(torch.int32)
            else:
                starts = torch.full((count,), frame, dtype=torch.int32, device=self.device)
            self._put_at_frames(worlds, starts)
        self._gather()
        self._observe()

    def reset_at(self, worlds: torch.Tensor, frames: torch.Tensor) -> None:
        """Put the flagged worlds at the reference state of their own frames (one per flagged world, in order)."""
        self._put_at_frames(worlds, frames.to(device=self.device, dtype=torch.int32))
        self._gather()
        self._observe()

    def _put_at_frames(self, worlds: torch.Tensor, starts: torch.Tensor) -> None:
        """The flagged worlds at the reference state (`start_q`) of `starts`, one frame per flagged world."""
        self.frame[worlds] = starts[:, None].expand(-1, self.num_characters)
        if self.episode_last is not None:
            self.last_frame[worlds] = self.episode_last[starts.long()]
        self.episode_length_buf[worlds] = 0
        self.reset_world.copy_(worlds.to(torch.int32))
        self._reference_reset_coords()
        self._write_reset_states()
        ref, s = self.reference, self.scene
        if self.num_props:
            frame_world = self.frame_wp.reshape((self.num_worlds, self.num_characters))
            for state in (s.state_0, s.state_1):
                wp.launch(prop_kernels.write_prop_reset, dim=(self.num_worlds, self.num_props),
                          inputs=[self.reset_world_wp, frame_world, ref.prop_pos, ref.prop_rot, ref.prop_vel,
                                  ref.prop_ang_vel, s.prop_coord, s.prop_dof, s.coords_per_world,
                                  s.dofs_per_world, ref.frames, s.world_offset],
                          outputs=[state.joint_q, state.joint_qd], device=self.wp_device)
        mask = wp.to_torch(self.articulation_mask)
        mask.copy_(worlds.repeat_interleave(self.articulations_per_world))
        newton.eval_fk(s.model, s.state_0.joint_q, s.state_0.joint_qd, s.state_0, mask=self.articulation_mask)
        # a world put on its reference has no tracking error; without this the flag of the step that ended
        # the previous episode would still be read (a rollout from frame 0 would look lost at frame 0)
        self.max_relaxed_d[worlds] = 0.0
        # a new episode's first action is not compared with the last one of the episode before
        wp.to_torch(self.has_prev_action_wp).view(self.num_worlds, self.num_characters)[worlds] = 0
        self.reset_world.zero_()

    def playback_env(self) -> TrackingEnv:
        """A one-world copy of this env (made at the first call) for the deterministic playbacks (`rollout`): the
        same reference, config and start poses, the settled ones included, in a scene of its own. World 0 of N
        steps as the only world of one does (to float rounding, 1e-6 m over the demo on either backend:
        benchmarks/RESULTS.md), so a playback costs the steps of one world, not of all the training worlds, and leaves
        their episodes as they were. An env of one world is its own."""
        if self.num_worlds == 1:
            return self
        if self._playback is None:
            self._playback = TrackingEnv(self.reference, dataclasses.replace(self.cfg, num_envs=1), device=self.device,
                                         starts_of=self)
        return self._playback

    def _free_root_coords(self) -> list[int]:
        """Where each free joint (every character's root, every prop) starts in a world's joint coordinates: their
        first three are positions, which sit `world_offset` apart from world to world."""
        s = self.scene
        roots = [int(c) for c in s.root_coord.numpy()]
        props = [int(c) for c in s.prop_coord.numpy()] if self.num_props and s.prop_coord is not None else []
        return roots + props

    def world_state(self) -> tuple[np.ndarray, np.ndarray]:
        """World 0's simulation state: Newton's joint coordinates [coords per world] and velocities [dofs per
        world], its free roots' positions without the world's offset (what `put_world_state` takes back)."""
        q, qd = self.world_state_on_device()
        return self.world_state_to_host(q.cpu().numpy(), qd.cpu().numpy())

    def world_state_on_device(self) -> tuple[torch.Tensor, torch.Tensor]:
        """World 0's joint coordinates and velocities as they are in the simulation (views of the device state,
        positions still offset by the world's place): what a playback copies step by step without leaving the device
        and hands to `world_state_to_host` once at its end."""
        s = self.scene
        return (wp.to_torch(s.state_0.joint_q)[:s.coords_per_world],
                wp.to_torch(s.state_0.joint_qd)[:s.dofs_per_world])

    def world_state_to_host(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`world_state_on_device`'s arrays [..., coords] / [..., dofs], copied to the host, as `world_state` gives
        them: float64, free roots' positions without the world's offset."""
        q, qd = np.asarray(q).astype(np.float64), np.asarray(qd).astype(np.float64)
        offset = self.scene.world_offset.numpy()[0]
        for c in self._free_root_coords():
            q[..., c:c + 3] -= offset
        return q, qd

    def put_world_state(self, frame: int, q: np.ndarray, qd: np.ndarray) -> None:
        """Every world at a recorded state (`world_state` of this scene's layout) and at reference frame `frame`,
        as a reset puts them at a reference state: a re-clean's playback goes on from its previous playback's state
        at the frame before the first key's window (`rollout`'s `start`)."""
        s, n = self.scene, self.num_worlds
        q_t = torch.as_tensor(np.asarray(q, np.float32), device=self.device).expand(n, -1).clone()
        qd_t = torch.as_tensor(np.asarray(qd, np.float32), device=self.device).expand(n, -1).clone()
        offsets = wp.to_torch(s.world_offset)
        for c in self._free_root_coords():
            q_t[:, c:c + 3] += offsets
        for state in (s.state_0, s.state_1):
            wp.to_torch(state.joint_q).view(n, -1).copy_(q_t)
            wp.to_torch(state.joint_qd).view(n, -1).copy_(qd_t)
        newton.eval_fk(s.model, s.state_0.joint_q, s.state_0.joint_qd, s.state_0)
        self.frame.fill_(int(frame))
        self.episode_length_buf.zero_()
        self.max_relaxed_d.zero_()
        wp.to_torch(self.has_prev_action_wp).zero_()
        self._gather()
        self._observe()

    def _resolve_start_frames(self, frames: torch.Tensor) -> None:
        """Make RSI start episodes at `frames` too, frames whose reference penetrates itself: each is settled once
        (`settle_start`, all worlds at a time) and resets there write the settled joint coordinates (`start_q`).
        A clip whose arms are near the body all through (the corrupted jump) otherwise leaves RSI three frames of
        160, and no episode is ever started in the run-up to the take-off."""
        ref, n, m, q = self.reference, self.num_worlds, self.num_characters, self.q_dim
        start_q = wp.to_torch(ref.q).clone()  # [M*F, q]
        every = torch.ones(n, dtype=torch.bool, device=self.device)
        for chunk in frames.split(n):
            starts = torch.full((n,), int(chunk[-1]), dtype=torch.int32, device=self.device)
            starts[:chunk.numel()] = chunk.to(torch.int32)
            self._put_at_frames(every, starts)
            self.settle_start(self.cfg.termination.settle_control_steps)
            settled = wp.to_torch(self.q).view(n, m, q)[:chunk.numel()]
            for c in range(m):
                start_q[c * ref.frames + chunk.long()] = settled[:, c]
        self._start_q_torch = start_q  # the Warp view below does not own the memory
        self.start_q = wp.from_torch(start_q)
        self.start_frames = torch.unique(torch.cat([self.start_frames, frames.to(self.start_frames.dtype)]))

    def settle_start(self, control_steps: int) -> None:
        """Push apart the bodies of every world's start pose (after `reset`, all worlds at a reference frame).

        The worlds step `control_steps` times with each root put back at its reference pose after every step and
        the joints driven to the reference coordinates, so the contacts move interpenetrating limbs out of each
        other while the rest of the pose stays; the joints keep where they ended, with the reference's velocities.
        """
        s = self.scene
        self.reset_world.fill_(1)
        self._reference_reset_coords()
        reset_q, reset_qd = wp.to_torch(self.reset_q_wp), wp.to_torch(self.reset_qd_wp)
        ref_coords, ref_rates = reset_q[:, 7:].clone(), reset_qd.clone()
        wp.to_torch(self.target_q).copy_(ref_coords)

        def write(rates):
            reset_qd.copy_(rates)
            self._write_reset_states()
            # that also set the drive targets to the written pose; drive to the reference instead
            wp.launch(agent_kernels.scatter_joint_targets, dim=self.num_agents,
                      inputs=[self.target_q, s.coord_map, s.coords_per_world], outputs=[s.control.joint_target_q],
                      device=self.wp_device)
            newton.eval_fk(s.model, s.state_0.joint_q, s.state_0.joint_qd, s.state_0)

        still = torch.zeros_like(ref_rates)
        for _ in range(control_steps):
            self.scene.simulate()
            self._gather()
            reset_q[:, 7:] = wp.to_torch(self.q)  # the joints where the contacts left them, the root as it was
            write(still)
        write(ref_rates)
        self.reset_world.zero_()
        self.max_relaxed_d.zero_()
        wp.to_torch(self.has_prev_action_wp).zero_()
        self._gather()
        self._observe()

    def _reference_reset_coords(self) -> None:
        """reset_q / reset_qd of the agents of the worlds flagged in reset_world: the reference at their frame
        (its root raised out of the ground, `reference.start_lift`)."""
        ref = self.reference
        wp.launch(tk.reset_coords, dim=self.num_agents,
                  inputs=[self._agent_reset_mask(), self.ref_index_wp, self.frame_wp, ref.start_root_pos,
                          ref.root_rot, ref.root_lin_vel, ref.root_ang_vel, self.start_q, ref.qd, ref.frames],
                  outputs=[self.reset_q_wp, self.reset_qd_wp], device=self.wp_device)

    def _write_reset_states(self) -> None:
        """reset_q / reset_qd of the worlds flagged in reset_world into both simulation states (and the drive
        targets: the written pose)."""
        s = self.scene
        for state in (s.state_0, s.state_1):
            wp.launch(agent_kernels.write_reset_state, dim=self.num_agents,
                      inputs=[self.reset_world_wp, self.reset_q_wp, self.reset_qd_wp, s.coord_map, s.dof_map,
                              s.root_coord, s.root_dof, s.coords_per_world, s.dofs_per_world, s.world_offset],
                      outputs=[state.joint_q, state.joint_qd, s.control.joint_target_q], device=self.wp_device)

    def _agent_reset_mask(self) -> wp.array:
        return wp.from_torch(self.reset_world.repeat_interleave(self.num_characters).contiguous())

    def _gather(self) -> None:
        s = self.scene
        wp.launch(agent_kernels.gather_agent_state, dim=self.num_agents,
                  inputs=[s.state_0.body_q, s.state_0.body_qd, s.state_0.joint_q, s.state_0.joint_qd, s.body_map,
                          s.coord_map, s.dof_map, s.bodies_per_world, s.coords_per_world, s.dofs_per_world,
                          s.world_offset],
                  outputs=[self.body_pos, self.body_rot, self.body_lin_vel, self.body_ang_vel, self.q, self.qd],
                  device=self.wp_device)
        if self.num_props:
            wp.launch(prop_kernels.gather_props, dim=(self.num_worlds, self.num_props),
                      inputs=[s.state_0.body_q, s.state_0.body_qd, s.prop_body, s.bodies_per_world, s.world_offset],
                      outputs=[self.prop_pos, self.prop_rot, self.prop_vel], device=self.wp_device)

    def _apply_actions(self, actions_wp: wp.array) -> None:
        ref, lay = self.reference, self.layout
        # the reference coordinates one frame ahead, per agent (row ref_index * F + frame + 1, clamped)
        rows = (wp.to_torch(self.ref_index_wp).long() * ref.frames
                + (self.frame.reshape(-1).long() + 1).clamp(max=ref.frames - 1))
        wp.to_torch(self.ref_q_next).copy_(ref.pd_base_q_torch()[rows])
        base_mode = tk.BASE_HYBRID if self.cfg.action.pd_base == "hybrid" else tk.BASE_NEXT
        wp.launch(tk.pd_targets, dim=self.num_agents,
                  inputs=[actions_wp, self.q, self.ref_q_next, lay.joint_kind, lay.coord_start, lay.lower, lay.upper,
                          float(self.cfg.action.residual_scale), int(base_mode)],
                  outputs=[self.target_q, self.alpha], device=self.wp_device)
        if ref.target_offset is not None:  # a re-clean's keys, their velocity fed forward
            wp.launch(tk.add_target_offset, dim=(self.num_agents, self.q_dim),
                      inputs=[ref.target_offset, self.ref_index_wp, self.frame_wp, ref.frames, lay.lower, lay.upper],
                      outputs=[self.target_q], device=self.wp_device)
        if self.cfg.action.target_lowpass > 0:  # has_prev_action: this episode has had a step (the reward sets it)
            wp.launch(tk.lowpass_targets, dim=(self.num_agents, self.q_dim),
                      inputs=[self.has_prev_action_wp, float(self.cfg.action.target_lowpass)],
                      outputs=[self.target_q, self.prev_target_wp], device=self.wp_device)
        s = self.scene
        wp.launch(agent_kernels.scatter_joint_targets, dim=self.num_agents,
                  inputs=[self.target_q, s.coord_map, s.coords_per_world], outputs=[s.control.joint_target_q],
                  device=self.wp_device)

    def _reward_and_termination(self, actions_wp: wp.array) -> None:
        ref, lay = self.reference, self.layout
        wp.launch(agent_kernels.pd_torques, dim=(self.num_agents, self.q_dim),
                  inputs=[self.target_q, self.q, self.qd, lay.stiffness, lay.damping, lay.effort],
                  outputs=[self.tau], device=self.wp_device)
        wp.launch(tk.reward_and_termination, dim=self.num_agents,
                  inputs=[self.parents, self.body_pos, self.body_rot, self.body_ang_vel, ref.body_pos, ref.body_rot,
                          ref.body_ang_vel, self.ref_index_wp, self.frame_wp, ref.rho, ref.pose_weight, self.tau,
                          self.qd, self.reward_params, ref.frames],
                  outputs=[self.reward_wp, self.terminated_wp, self.terms_wp, self.max_relaxed_d_wp],
                  device=self.wp_device)
        rc = self.cfg.reward
        wp.launch(end_effector_kernels.end_effector_reward, dim=self.num_agents,
                  inputs=[self.body_pos, ref.body_pos, self.ref_index_wp, self.frame_wp, ref.rho, self.effector_body,
                          float(self.cfg.termination.kappa), ref.frames, rc.w_end_effector, rc.k_end_effector],
                  outputs=[self.reward_wp, self.end_effector_term_wp], device=self.wp_device)
        f = self._feet
        wp.launch(contact_kernels.foot_slip_reward, dim=self.num_agents,
                  inputs=[self.body_pos, self.body_rot, self.body_lin_vel, f.body, f.shape_start, f.shape_end,
                          f.shapes, rc.foot_contact_height, rc.w_foot_slip, rc.k_foot_slip],
                  outputs=[self.reward_wp, self.foot_slip_term_wp], device=self.wp_device)
        wp.launch(contact_kernels.action_rate_reward, dim=self.num_agents,
                  inputs=[actions_wp, rc.w_action_rate, rc.k_action_rate],
                  outputs=[self.prev_actions_wp, self.has_prev_action_wp, self.reward_wp, self.action_rate_term_wp],
                  device=self.wp_device)
        if self.num_props:
            wp.launch(prop_kernels.prop_tracking_reward, dim=self.num_agents,
                      inputs=[self.prop_pos, self.prop_vel, ref.prop_pos, ref.prop_vel, self.frame_wp,
                              self.num_characters, ref.frames, rc.w_object, rc.k_object_pos, rc.k_object_vel],
                      outputs=[self.reward_wp, self.prop_term_wp], device=self.wp_device)
        if ref.frame_weight is not None:  # keyed frames weigh more (warpclean reclean); the torch view writes through
            rows = (wp.to_torch(self.ref_index_wp).long() * ref.frames
                    + self.frame.reshape(-1).long().clamp(max=ref.frames - 1))
            self.rewards_agent.view(-1).mul_(ref.frame_weight[rows])

    def _observe(self) -> None:
        ref = self.reference
        wp.launch(tk.observations, dim=self.num_agents,
                  inputs=[self.parents, self.body_pos, self.body_rot, self.body_lin_vel, self.body_ang_vel, self.qd,
                          ref.observed_body_pos, ref.observed_body_lin_vel, self.ref_index_wp, self.frame_wp,
                          self.future_offsets, ref.frames],
                  outputs=[self.obs_wp], device=self.wp_device)
        if self.num_characters > 1:
            wp.launch(agent_kernels.other_characters_obs, dim=self.num_agents,
                      inputs=[self.body_pos, self.body_rot, self.num_characters, self.own_obs_dim],
                      outputs=[self.obs_wp], device=self.wp_device)
        if self.num_props:
            wp.launch(prop_kernels.prop_observations, dim=(self.num_agents, self.num_props),
                      inputs=[self.body_pos, self.body_rot, self.prop_pos, self.prop_vel, ref.prop_pos, self.frame_wp,
                              self.num_characters, ref.frames, self.own_obs_dim + self.others_obs_dim],
                      outputs=[self.obs_wp], device=self.wp_device)


class _FootShapes:
    """The character's foot bodies and their collision shapes, as `contact_reward.foot_slip_reward` takes them."""

    def __init__(self, character, device):
        from ..sim.shapes import build_shape_table

        table = build_shape_table([("c", character)])
        self.shapes = table.to_device(device)
        bodies = [character.body_index(name) for name in character.foot_bodies]
        ranges = [table.body_shape_range(0, b) for b in bodies]
        i32 = lambda x: wp.array(np.asarray(x, np.int32).reshape(-1), dtype=wp.int32, device=device)  # noqa: E731
        self.body = i32(bodies)
        self.shape_start = i32([r[0] for r in ranges])
        self.shape_end = i32([r[1] for r in ranges])
