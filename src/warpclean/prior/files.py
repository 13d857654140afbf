"""A prior as files: the policy (actor and critic with their observation normalisers, no optimiser state: the
shipped policies' format, which `CleanConfig.init_policy` reads) and a JSON beside it with the clips it saw and its
figures."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from ..atomic import atomic_path, write_text_atomic

KEPT = ("actor_state_dict", "critic_state_dict", "iter")


def write_prior(run_dir: str | Path, summary: dict, out: str | Path) -> tuple[Path, Path]:
    """The run's latest policy to `out` and its summary to `out` with the suffix .json, each written atomically;
    returns both paths."""
    out = Path(out)
    checkpoint = torch.load(Path(run_dir) / summary["policy"], map_location="cpu", weights_only=False)
    with atomic_path(out) as tmp:
        torch.save({k: checkpoint[k] for k in KEPT if k in checkpoint}, tmp)
    info = out.with_suffix(".json")
    write_text_atomic(info, json.dumps(prior_record(summary, out.name), indent=1) + "\n")
    return out, info


def prior_record(summary: dict, policy_name: str) -> dict:
    """The JSON beside a prior's policy: its summary, with the networks and the action it was trained with in the
    shipped policies' record fields ("ppo", "action"), so that a cleanup starting from it builds the same ones
    (`train.shipped.use_shipped_policy`)."""
    cfg = summary["config"]
    return dict(summary, kind="prior", policy=policy_name,
                ppo={k: cfg["ppo"][k] for k in ("hidden_dims", "activation")},
                action={k: cfg["env"]["action"][k] for k in ("residual_scale", "pd_base", "velocity_feedforward")})
