"""What `analyze` says about a clip's props (a ball): contact frames, the launch, and trajectory errors.

- Contact: a frame where the gap between the prop's sphere and some body shape (exact boxes, see
  `warpclean.kernels.props`) is at most `contact_m` (1 cm).
- Launch: the first frame whose forward-difference speed |p[t+1] - p[t]| * fps exceeds `launch_speed_m_s`, i.e.
  the last frame the ball is still where it was: the frame a real contact has to happen. The distance between the
  ball and the nearest foot shape there is what a phantom contact shows (the kick demo's is 10 cm on purpose).
- `prop_trajectory_error(refined, reference)`: mean and max distance of the ball centres over the frames.

Z up, metres, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import quat
from ..clip import Clip, Prop
from ..kernels import props as props_k


@dataclass(frozen=True)
class PropAnalysisConfig:
    contact_m: float = 0.01
    """A frame is a contact frame when the prop's surface is this close to some body shape (or inside it), m."""
    launch_speed_m_s: float = 1.0
    """The launch is the first frame the prop's speed exceeds this, m/s."""


def prop_speed(pos_w: np.ndarray, fps: float) -> np.ndarray:
    """Forward-difference speed [T] (m/s) of positions [T, 3]; the last frame repeats the one before (0 for T = 1)."""
    if pos_w.shape[0] < 2:
        return np.zeros(pos_w.shape[0])
    v = np.linalg.norm(np.diff(pos_w, axis=0), axis=1) * fps
    return np.concatenate([v, v[-1:]])


def launch_frame(prop: Prop, fps: float, threshold_m_s: float = PropAnalysisConfig.launch_speed_m_s) -> int | None:
    """The first frame whose speed exceeds `threshold_m_s`, None if the prop never moves that fast."""
    fast = np.flatnonzero(prop_speed(prop.pos_w, fps) > threshold_m_s)
    return int(fast[0]) if fast.size else None


def sphere_shape_distance_np(centre: np.ndarray, radius: float, body_pos: np.ndarray, body_rot: np.ndarray,
                             kind: np.ndarray, p0_b: np.ndarray, p1_b: np.ndarray, shape_radius: np.ndarray,
                             half: np.ndarray) -> np.ndarray:
    """Float64 twin of `kernels.props.sphere_shape_distance`, broadcast over leading axes: the surface gap, m.

    centre [..., 3]; body_pos [..., 3], body_rot [..., 4] (x y z w) the shape's body; kind [...] (SHAPE_BOX or
    not); p0_b, p1_b [..., 3] capsule-fit segment in the body frame; shape_radius [...]; half [..., 3].
    """
    a0 = body_pos + quat.rotate(body_rot, p0_b)
    a1 = body_pos + quat.rotate(body_rot, p1_b)
    d = a1 - a0
    dd = np.sum(d * d, -1)
    s = np.clip(np.sum((centre - a0) * d, -1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    seg = np.linalg.norm(centre - (a0 + s[..., None] * d), axis=-1) - shape_radius - radius
    local = quat.rotate(quat.conj(body_rot), centre - body_pos) - 0.5 * (p0_b + p1_b)
    e = np.abs(local) - half
    box = np.linalg.norm(np.maximum(e, 0.0), axis=-1) + np.minimum(e.max(-1), 0.0) - radius
    return np.where(kind == props_k.SHAPE_BOX, box, seg)


def shape_distances(prop: Prop, pos: wp.array, rot: wp.array, dev, device) -> np.ndarray:
    """Gap [T, S] (m) between the prop and every shape of `dev` (an `artifacts.DeviceShapes`), on device."""
    t = prop.frames
    out = wp.empty((t, dev.count), dtype=float, device=device)
    centre = wp.array(prop.pos_w.astype(np.float32), dtype=wp.vec3, device=device)
    wp.launch(props_k.prop_shape_distances, dim=(t, dev.count),
              inputs=[pos, rot, dev.char_base, dev.char_bodies, *dev.table(), centre, float(prop.radius)],
              outputs=[out], device=device)
    return out.numpy().astype(np.float64)


def analyze_props(clip: Clip, pos: wp.array, rot: wp.array, dev, shape_names: list[tuple[str, str, str]],
                  device, config: PropAnalysisConfig = PropAnalysisConfig()) -> list[dict]:
    """The "props" entries of the analysis JSON, one per prop (an empty list for a clip without props).

    pos, rot: body poses of every character, flattened as `artifacts.device_poses` gives them; dev, shape_names:
    the `DeviceShapes` and `ShapeTable.names` of the same characters.
    """
    feet = {(c, b) for m in clip.characters for c, b in [(m.name, f) for f in m.character.foot_bodies]}
    foot_shapes = np.array([(c, b) in feet for c, b, _ in shape_names], bool)
    entries = []
    for prop in clip.props:
        gap = shape_distances(prop, pos, rot, dev, device)  # [T, S]
        nearest = gap.min(axis=1)
        speed = prop_speed(prop.pos_w, clip.fps)
        launch = launch_frame(prop, clip.fps, config.launch_speed_m_s)
        foot_d, foot = None, None
        if launch is not None and foot_shapes.any():
            row = np.where(foot_shapes, gap[launch], np.inf)
            s = int(np.argmin(row))
            foot_d, foot = round(float(row[s]), 6), list(shape_names[s][:2])
        entries.append({
            "name": prop.name, "radius_m": float(prop.radius), "mass_kg": float(prop.mass),
            "friction": float(prop.friction), "restitution": float(prop.restitution),
            "contact_threshold_m": config.contact_m,
            "contact_frames": [int(f) for f in np.flatnonzero(nearest <= config.contact_m)],
            "launch_speed_threshold_m_s": config.launch_speed_m_s, "launch_frame": launch,
            "launch_foot": foot, "foot_distance_at_launch_m": foot_d,
            "per_frame": {"distance_m": [round(float(x), 6) for x in nearest],
                          "speed_m_s": [round(float(x), 6) for x in speed]},
        })
    return entries


def prop_trajectory_error(refined: Prop, reference: Prop) -> dict:
    """Mean and max distance (m) between the two props' centres over their common frames (same frame rate)."""
    n = min(refined.frames, reference.frames)
    if n == 0:
        raise ValueError("props without frames")
    d = np.linalg.norm(refined.pos_w[:n] - reference.pos_w[:n], axis=1)
    return {"name": reference.name, "frames": int(n), "mean_m": float(d.mean()), "max_m": float(d.max()),
            "max_frame": int(np.argmax(d))}
