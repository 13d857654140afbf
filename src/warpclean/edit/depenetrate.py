"""Arm depenetration: each arm turned out of the body at its root joint where the reference has it inside, before
training.

A video capture often puts a forearm or a hand through the torso or a thigh: the depth ambiguity of one camera
turns the shoulder a few degrees too far. The paper's relaxation (kappa * rho_t) lets the simulated character leave
such a pose, and the collisions push the arm out as far as the surface, but the reference it tracks still has the
arm inside (its own torso, or another character's), so the pose played back is the capture's error pressed against
the body. This pass moves the reference instead: the arm turned at its root joint (the shoulder) by about the
smallest rotation that takes its capsules out of the rest of the body (to `target_depth_m`), the elbow and wrist
keeping the capture's angles.

The search: turns about `DIRECTIONS` (axes fixed in the parent body, the torso) at every angle up to
`max_turn_rad`, each pose's depth by the analysis' pairs and kernel (`arm_sweep.swung_depths`); per frame and axis
the smallest angle that clears. The axis is then chosen over the whole clip at once (a shortest path, Viterbi): the
smallest turn each frame plus `switch_cost` per radian the turn jumps between frames, so the correction does not
flip between two near-equal axes from frame to frame. The turn found is low-passed over time (a frame-wise search
follows every wobble of the depth into the arm) and the search runs again on what the low-pass left in, up to
`passes` times. Where the capture has no penetration nothing moves, and the turn grows from zero as a penetration
does, so the pass adds no pop.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from .. import quat
from ..character import Character
from ..clip import CharacterMotion, Clip
from ..curves import lowpass_frames
from ..kinematics import body_transforms
from .arm_sweep import ChainPairs, chain_pairs, first_reach, swung_depths

# turn axes in the parent body's frame: the 26 directions of a cube's faces, edges and corners
DIRECTIONS = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
DIRECTIONS /= np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)


@dataclass(frozen=True)
class DepenetrateCfg:
    target_depth_m: float = 0.0
    """Depth an arm is taken out to (0: touching the body, as the simulation's collisions leave it; negative: a gap
    that wide), m."""
    max_turn_rad: float = 0.8
    """Largest turn searched, rad. A frame no turn up to this clears keeps its arm as captured: such an arm is
    caught where two bodies overlap (two characters' torsos), which a turn of the arm does not part."""
    angle_steps: int = 41
    """Angles searched from 0 to max_turn_rad (the clearing angle is interpolated between them)."""
    switch_cost: float = 1.0
    """Cost of the turn jumping between frames, per radian, against one radian more of turn."""
    smooth_s: float = 0.1
    """Low-pass (Gaussian FWHM, s) of each pass's turn over time (0: the frame-wise turn as found)."""
    passes: int = 6
    """Search-and-low-pass passes at most; each takes out what the low-pass left of the last one's penetration."""
    tolerance_m: float = 1e-4
    """Depth above the target still left as it is, m."""
    device: str | None = None
    """Warp device of the forward kinematics and the depth kernel (None: Warp's default)."""


def arm_roots(ch: Character) -> list[int]:
    """Root body of each hand's chain: its highest ancestor below a body that branches (the upper arm under the
    torso for the humanoid)."""
    parents = ch.parents
    children = np.bincount(parents[parents >= 0], minlength=ch.body_count)
    roots = []
    for hand in ch.hand_bodies:
        b = ch.body_index(hand)
        while parents[b] >= 0 and children[parents[b]] == 1:
            b = int(parents[b])
        roots.append(b)
    return roots


def clearing_turns(depth: np.ndarray, angles: np.ndarray, target_depth_m: float) -> tuple[np.ndarray, np.ndarray]:
    """From depths [T, D, K] of each axis and angle: per frame and axis the smallest angle whose depth is at most
    target_depth_m [T, D] (where none is: 0, the arm left as it is) and whether it clears [T, D]."""
    t, d, k = depth.shape
    flat = depth.reshape(t * d, k)
    turn = first_reach(-flat, angles, -target_depth_m)
    clears = np.isfinite(turn)
    turn = np.where(clears, turn, 0.0)
    return turn.reshape(t, d), clears.reshape(t, d)


def choose_axes(turn: np.ndarray, clears: np.ndarray, directions: np.ndarray, switch_cost: float) -> np.ndarray:
    """Per frame the axis index [T] minimising, over the whole clip, the turn of every frame plus switch_cost times
    how far the turn (a rotation vector) jumps between frames; an axis that does not clear costs 10 rad more."""
    t, d = turn.shape
    rotvec = turn[..., None] * directions[None]  # [T, D, 3]
    cost = turn + np.where(clears, 0.0, 10.0)
    total = cost[0].copy()
    back = np.zeros((t, d), dtype=np.int64)
    for i in range(1, t):
        jump = np.linalg.norm(rotvec[i][:, None] - rotvec[i - 1][None], axis=-1)  # [D now, D before]
        step = total[None, :] + switch_cost * jump
        back[i] = np.argmin(step, axis=1)
        total = cost[i] + step[np.arange(d), back[i]]
    path = np.zeros(t, dtype=np.int64)
    path[-1] = int(np.argmin(total))
    for i in range(t - 1, 0, -1):
        path[i - 1] = back[i, path[i]]
    return path


def _clearing_turn(motions: list[CharacterMotion], pairs: ChainPairs, need: np.ndarray, cfg: DepenetrateCfg
                   ) -> np.ndarray:
    """Per frame the turn (rotation vector [T, 3] in the parent body's frame) that clears the arm of `pairs`, zero
    where `need` is False."""
    c, root = pairs.c, pairs.root
    m = motions[c]
    ch = m.character
    angles = np.linspace(0.0, cfg.max_turn_rad, cfg.angle_steps)
    idx = np.flatnonzero(need)  # the search only where the arm is in (a later pass: a few frames)
    some = [CharacterMotion(o.name, o.root_pos_w[idx], o.root_rot_w[idx], o.joint_rot_b[idx], o.character)
            for o in motions]
    parent_w = quat.normalize(body_transforms(some[c], cfg.device)[1][:, ch.parents[root]])
    depth = np.stack([swung_depths(some, pairs, quat.rotate(parent_w, np.broadcast_to(a, (idx.size, 3))), angles,
                                   cfg.device) for a in DIRECTIONS], axis=1)  # [T', D, K]
    turn = np.zeros((m.frames, len(DIRECTIONS)))
    clears = np.ones((m.frames, len(DIRECTIONS)), bool)
    turn[idx], clears[idx] = clearing_turns(depth, angles, cfg.target_depth_m)
    path = choose_axes(turn, clears, DIRECTIONS, cfg.switch_cost)
    return DIRECTIONS[path] * turn[np.arange(m.frames), path][:, None]


def _depenetrate_arm(motions: list[CharacterMotion], c: int, root: int, fps: float, cfg: DepenetrateCfg,
                     step_done=lambda: None) -> dict:
    m = motions[c]
    pairs = chain_pairs(motions, c, root, cfg.device)  # the characters' shapes do not change: built once
    zero = np.zeros((m.frames, 3))

    def depths():
        return swung_depths(motions, pairs, zero, np.zeros(1), cfg.device)[:, 0]

    before = now = depths()
    total = np.zeros((m.frames, 3))
    for _ in range(cfg.passes):
        need = now > cfg.target_depth_m + cfg.tolerance_m
        if not need.any():
            break
        # what the low-pass shaves off a peak the next pass takes out
        turn = _clearing_turn(motions, pairs, need, cfg)
        if cfg.smooth_s > 0:
            turn = lowpass_frames(turn, fps, cfg.smooth_s)
        m.joint_rot_b[:, root] = quat.normalize(quat.mul(quat.from_rotvec(turn), m.joint_rot_b[:, root]))
        total += turn  # rotation vectors summed: the record's largest turn is approximate
        now = depths()
        step_done()
    size = np.linalg.norm(total, axis=-1)
    return {"frames_turned": int((size > 1e-6).sum()), "max_turn_rad": round(float(size.max()), 5),
            "depth_max_m": {"before": round(float(before.max(initial=0.0)), 5),
                            "after": round(float(now.max(initial=0.0)), 5)}}


def depenetrate_arms(clip: Clip, cfg: DepenetrateCfg = DepenetrateCfg(), progress: bool = False
                     ) -> tuple[Clip, dict]:
    """A copy of `clip` with every character's arms turned at their root joints out of its own body and the other
    characters'; and per character and arm the frames turned, the largest turn (rad) and the arm's deepest
    penetration before and after (m). progress: a bar with ETA on stderr (about 15 s a minute of capture on a
    2-core CPU), over each arm's passes."""
    from ..train.progress import ProgressBar

    out = clip.copy()
    arms_of = [arm_roots(m.character) for m in out.characters]
    steps = cfg.passes * sum(len(a) for a in arms_of)
    bar = ProgressBar(steps, None, enabled=progress)
    t0 = time.monotonic()
    done = 0

    def step_done():
        nonlocal done
        done += 1
        bar.update(done, time.monotonic() - t0)

    record = {"characters": []}
    for c, (m, roots) in enumerate(zip(out.characters, arms_of)):  # each against the others as left by the earlier
        arms = {}
        for root in roots:
            first = done
            arms[m.character.body_names[root]] = _depenetrate_arm(out.characters, c, root, float(clip.fps), cfg,
                                                                  step_done)
            done = first + cfg.passes  # an arm cleared in fewer passes: the rest of its share is done
            bar.update(done, time.monotonic() - t0)
        m.joint_rot_b[:] = quat.continuous(m.joint_rot_b)
        record["characters"].append({"name": m.name, "arms": arms})
    bar.close()
    return out, record
