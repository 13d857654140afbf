"""Iterative learning control of the keyed joints' PD targets in a re-clean.

A warm-started policy plays a new key only approximately: its residuals were learnt for the pose the clip had there
before, and the drive lags and sags under load. Training closes that gap slowly (the demo's keyed elbow went from
9.5 to 5.0 deg over 100 train s on an H100, benchmarks/RESULTS.md), though the playback says exactly how far off each
key is. So after each evaluation's playback the keyed joint's remaining error at its key, in the joint's own
coordinates (the Euler angles or the hinge angle the PD target is written in), is added, times a gain, to that
key's correction, and the PD targets get the corrections through the reference's target offset, each spread over
the key's blend window by a raised cosine. Only the actuation changes: where the joint goes is still the
simulation's doing, and the playback that is checked is the simulated one.

A correction learnt from a playback that lost the clip would correct a fall, not a key: only playbacks that held
the whole clip update it (a scratch re-clean starts correcting once it plays the clip).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import quat
from ..atomic import write_text_atomic
from ..clip import Clip
from ..env.layout import KIND_SPHERICAL, JointLayout
from ..env.reference_math import _wrap, euler_xyz_near, joint_coords
from . import KeyLayer, keyable_joints


@dataclass
class KeyCorrection:
    """Per key (character index, joint, key frame) a correction of the joint's PD target coordinates.

    keyed: the clip the keys are blended into (its frames and fps are the layer's). gain: of each learning step;
    max_rad: bound of each coordinate's correction.
    """

    layer: KeyLayer
    keyed: Clip
    window_s: float
    gain: float
    max_rad: float
    layout: JointLayout = None
    corrections: dict[tuple[int, str], np.ndarray] = field(default_factory=dict)  # -> [K, coords] rad
    updates: int = 0
    charts: dict[tuple[int, str], np.ndarray] = field(default_factory=dict)  # keyed clip's coords at the keys

    def __post_init__(self):
        self.layout = self.layout or JointLayout.from_character(self.layer.character)
        index = {c.name: m for m, c in enumerate(self.keyed.characters)}
        for name, joints in self.layer.keys.items():
            coords = joint_coords(self.keyed.characters[index[name]], self.layout)
            for joint, k in joints.items():
                j = self.layout.names.index(joint)
                s, n = int(self.layout.coord_start[j]), int(self.layout.coord_count[j])
                self.corrections.setdefault((index[name], joint), np.zeros((len(k.frames), n)))
                self.charts[(index[name], joint)] = coords[k.frames, s:s + n]

    def key_coord_errors(self, played: Clip) -> dict[tuple[int, str], np.ndarray]:
        """Key minus played joint coordinates [K, coords] (rad) at each key's frame, per (character, joint), in the
        chart the PD targets use there: the keyed clip's own continuous coordinates."""
        bodies = keyable_joints(self.layer.character)
        out = {}
        for (m, joint), chart in self.charts.items():
            motion = played.characters[m]
            k = self.layer.keys[motion.name][joint]
            j, b = self.layout.names.index(joint), bodies[joint]
            got = quat.normalize(motion.joint_rot_b[k.frames, b])
            want = quat.normalize(k.rot_b)
            if self.layout.joint_kind[j] == KIND_SPHERICAL:
                err = euler_xyz_near(want, chart) - euler_xyz_near(got, chart)
            else:
                axis = self.layout.axis[j] / np.linalg.norm(self.layout.axis[j])
                angle = [2.0 * np.arctan2(r[..., :3] @ axis, r[..., 3]) for r in (want, got)]
                err = _wrap(angle[0] - angle[1])[:, None]
            out[(m, joint)] = err
        return out

    def update(self, played: Clip) -> None:
        """One learning step from a playback that held the whole clip: corrections += gain * error, each
        coordinate's correction kept within +-max_rad (a key the body cannot reach, say through the torso,
        must not wind it up without bound)."""
        for key, err in self.key_coord_errors(played).items():
            self.corrections[key] = np.clip(self.corrections[key] + self.gain * err, -self.max_rad, self.max_rad)
        self.updates += 1

    def offsets(self, control_hz: float, frames: int) -> np.ndarray:
        """The corrections as PD target offsets [M * frames, Q] of a reference at `control_hz` with `frames` frames
        per character (rows m * frames + t; past the clip's end, a tail): each key's spread over its window."""
        m_count = len(self.keyed.characters)
        out = np.zeros((m_count, frames, self.layout.num_coords))
        t = np.arange(frames) / control_hz
        half = 0.5 * self.window_s
        for (m, joint), c in self.corrections.items():
            k = self.layer.keys[self.keyed.characters[m].name][joint]
            j = self.layout.names.index(joint)
            s, n = int(self.layout.coord_start[j]), int(self.layout.coord_count[j])
            for key_time, ck in zip(k.frames / self.keyed.fps, c):
                d = np.abs(t - key_time)
                w = (np.where(d < half, 0.5 * (1.0 + np.cos(np.pi * d / half)), 0.0) if half > 0
                     else (d == d.min()).astype(float))
                out[m, :, s:s + n] += w[:, None] * ck[None, :]
        return out.reshape(m_count * frames, -1)

    def snapshot(self) -> tuple[dict, int]:
        return {k: v.copy() for k, v in self.corrections.items()}, self.updates

    def restore(self, snap: tuple[dict, int]) -> None:
        self.corrections, self.updates = {k: v.copy() for k, v in snap[0].items()}, snap[1]

    def to_json(self, snap: tuple[dict, int] | None = None) -> dict:
        """The corrections (or those of `snap`), in degrees per key: for reclean.json and a resumed run."""
        corrections, updates = snap or (self.corrections, self.updates)
        index = {m: c.name for m, c in enumerate(self.keyed.characters)}
        return {"updates": updates, "gain": self.gain,
                "keys": [{"character": index[m], "joint": joint,
                          "frames": self.layer.keys[index[m]][joint].frames.tolist(),
                          "correction_deg": np.degrees(c).round(4).tolist()}
                         for (m, joint), c in corrections.items()]}

    def from_json(self, saved: dict) -> tuple[dict, int]:
        """The snapshot `to_json` wrote (keys this layer does not have are left out, missing ones are 0)."""
        index = {c.name: m for m, c in enumerate(self.keyed.characters)}
        corrections = {k: np.zeros_like(v) for k, v in self.corrections.items()}
        for entry in saved["keys"]:
            key = (index.get(entry["character"]), entry["joint"])
            if key in corrections:
                corrections[key] = np.radians(np.asarray(entry["correction_deg"], np.float64)).reshape(
                    corrections[key].shape)
        return corrections, int(saved["updates"])


KEY_CORRECTION_FILE = "key_correction.json"  # in the run directory: the corrections as they stand


class KeyCorrectionOnDevice:
    """A `KeyCorrection` written into a reference's PD target offset, on top of what the offset already held (the
    keys' velocity fed forward). Made before the env (a CUDA graph captures the offset array, not its values).

    Every evaluation's playback passes through `after_playback` with its index in the run's evaluations, which
    keeps the corrections it was played with (`history`, saved with the latest ones in KEY_CORRECTION_FILE). The run
    plays back its best evaluated policy at the end, and `play_as` puts that evaluation's corrections back, so the
    final playback is the one that was evaluated. A resumed run takes the saved file; its first evaluation has the
    index of the checkpoint's, and the corrections go back to what that evaluation had (evaluations after the
    checkpoint were made again)."""

    def __init__(self, correction: KeyCorrection, reference, run_dir: Path, resume: bool):
        import warp as wp

        self.correction, self.reference = correction, reference
        rows = reference.num_characters * reference.frames
        if reference.target_offset is None:
            reference.target_offset = wp.zeros((rows, correction.layout.num_coords), dtype=float,
                                               device=reference.q.device)
        self.base = reference.target_offset.numpy().astype(np.float64)
        self.path = Path(run_dir) / KEY_CORRECTION_FILE
        self.history: list[tuple[dict, int]] = []  # the corrections each evaluation of the run was played with
        if resume and self.path.is_file():
            saved = json.loads(self.path.read_text())
            correction.restore(correction.from_json(saved))
            self.history = [correction.from_json(h) for h in saved.get("history", [])]
        self.apply()

    def apply(self) -> None:
        offsets = self.base + self.correction.offsets(self.reference.fps, self.reference.frames)
        self.reference.target_offset.assign(offsets.astype(np.float32))

    def save(self) -> None:
        c = self.correction
        write_text_atomic(self.path, json.dumps(dict(c.to_json(), history=[c.to_json(h) for h in self.history]),
                                                indent=1))

    def after_playback(self, index: int, played: Clip | None) -> None:
        """Keep the corrections evaluation `index` was played with; then, given its playback (one that held the
        whole clip and is not to be played back as the result), take a learning step from it. Saves either way."""
        if index < len(self.history):  # a resumed run makes the evaluations after its checkpoint again
            self.correction.restore(self.history[index])
            self.apply()
            del self.history[index:]
        self.history.append(self.correction.snapshot())
        if played is not None:
            self.correction.update(played)
            self.apply()
        self.save()

    def play_as(self, evaluations: list, chosen: dict | None) -> dict:
        """Put back the corrections `chosen` (one of the run's `evaluations`) was played with and return them as
        `KeyCorrection.to_json` writes them; the latest stay saved for a resume."""
        index = next((i for i, e in enumerate(evaluations) if e is chosen or e == chosen), None)
        if index is None or index >= len(self.history):
            return self.correction.to_json()
        latest = self.correction.snapshot()
        self.correction.restore(self.history[index])
        self.apply()
        played = self.correction.to_json()
        self.correction.restore(latest)
        return played
