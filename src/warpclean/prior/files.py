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
    write_text_atomic(info, json.dumps(dict(summary, policy=out.name), indent=1) + "\n")
    return out, info
