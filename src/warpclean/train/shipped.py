"""Policies trained on the GPU by our own code and shipped under assets/policies/, found by clip fingerprint, and
the tracking prior (`warpclean prior`, `prior.json` there when one is shipped) for every other one-character clip.

A CPU machine cannot learn a clip in minutes (60–80 control steps/s), so the main job on the bundled demo clip
starts from the policy we trained for exactly that clip; `assets/policies/<name>.json` records the fingerprint of
the clip it was trained on and the command that trained it.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from ..clip import Clip
from ..paths import assets_dir


def clip_fingerprint(clip: Clip) -> str:
    """A hash of the motion itself (fps, frames, rounded poses), independent of file format and names."""
    h = hashlib.sha256()
    h.update(f"{clip.fps:.6f}|{clip.frames}|{len(clip.characters)}".encode())
    for c in clip.characters:
        for arr in (c.root_pos_w, c.root_rot_w * np.sign(c.root_rot_w[..., 3:4] + 1e-12),
                    c.joint_rot_b * np.sign(c.joint_rot_b[..., 3:4] + 1e-12)):
            h.update(np.round(np.asarray(arr, np.float64), 4).tobytes())
    return h.hexdigest()[:16]


PRIOR_RECORD = "prior.json"  # the shipped tracking prior's record (`warpclean prior`), beside its policy


def shipped_policy_info(clip: Clip, folder=None) -> dict | None:
    """The record (`assets/policies/<name>.json`, with "path" added) of a policy shipped for this very clip, else
    that of the shipped tracking prior where the clip is one the prior can track (one character, no props), else
    None. folder: where the policies are (default: the package's)."""
    folder = assets_dir() / "policies" if folder is None else folder
    if not folder.is_dir():
        return None
    fp = clip_fingerprint(clip)
    for meta in sorted(folder.glob("*.json")):
        info = json.loads(meta.read_text())
        if info.get("clip_fingerprint") == fp and (folder / info["policy"]).is_file():
            return dict(info, path=str(folder / info["policy"]))
    prior = folder / PRIOR_RECORD
    if prior.is_file() and len(clip.characters) == 1 and not clip.props:
        info = json.loads(prior.read_text())
        if (folder / info["policy"]).is_file():
            return dict(info, path=str(folder / info["policy"]))
    return None


def use_shipped_policy(cfg, clip: Clip, folder=None) -> bool:
    """Start a CleanConfig from the policy shipped for this very clip (else the shipped prior,
    `shipped_policy_info`), with the networks it was trained with (hidden_dims, activation) and the action it was
    trained to output (residual scale, PD base, velocity feed-forward), whatever the defaults and the config are
    now. False when none is shipped for it."""
    info = shipped_policy_info(clip, folder)
    if info is None:
        return False
    cfg.init_policy = info["path"]
    # a record without it is of a policy trained before the switch existed: under the paper's servo
    cfg.env.action.velocity_feedforward = 0.0
    for key, value in info.get("ppo", {}).items():
        setattr(cfg.ppo, key, tuple(value) if key == "hidden_dims" else value)
    for key, value in info.get("action", {}).items():
        setattr(cfg.env.action, key, value)
    return True
