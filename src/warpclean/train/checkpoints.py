"""A run's checkpoints and the policies it starts from: save and find checkpoints (atomically), load a shipped
policy, a run's checkpoint or a saved actor, and adjust a loaded policy (observation clip, action std floor)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from ..atomic import atomic_path, write_text_atomic
from ..errors import InputError


def latest_checkpoint(run_dir: Path) -> Path | None:
    p = run_dir / "checkpoints" / "latest.pt"
    return p if p.exists() else None


def save_checkpoint(runner, run_dir: Path, progress: dict) -> None:
    ck = run_dir / "checkpoints"
    ck.mkdir(parents=True, exist_ok=True)
    it = runner.current_learning_iteration
    for name in (f"model_{it:05d}.pt", "latest.pt"):
        with atomic_path(ck / name) as tmp:
            runner.save(str(tmp), infos={"progress": progress})
    write_text_atomic(run_dir / "progress.json", json.dumps(progress, indent=1))


def actor_module(runner) -> torch.nn.Module:
    """The module holding the policy's weights (and observation normaliser): rsl-rl's actor or MAPPO's actors."""
    return runner.alg.actors if hasattr(runner.alg, "actors") else runner.alg.actor


def load_init_policy(runner, path: str, device, fresh_learning_rate: float) -> None:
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
        set_learning_rate(runner.alg, fresh_learning_rate)


def set_learning_rate(alg, learning_rate: float) -> None:
    """The algorithm's learning rate, where its adaptive schedule continues from, and its optimiser's."""
    alg.learning_rate = learning_rate
    for group in alg.optimizer.param_groups:
        group["lr"] = learning_rate


def actors_of(runner) -> list:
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


def load_init_actor(runner, path: str, device) -> None:
    """Replace the actor by a saved actor module (`best_actor.pt`: weights and observation normaliser)."""
    try:
        actor_module(runner).load_state_dict(torch.load(path, map_location=device, weights_only=False))
    except Exception as err:  # unreadable, or for other networks
        raise InputError(path, f"actor weights do not load ({str(err).strip().splitlines()[0]})") from None
