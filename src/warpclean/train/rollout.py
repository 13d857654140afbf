"""The deterministic playback of a policy over the clip (world 0 recorded, on the device), its record in the run
directory, and the refined clip made from it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import warp as wp

from ..atomic import atomic_path
from ..clip import Clip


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
    from ..retime import resample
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
