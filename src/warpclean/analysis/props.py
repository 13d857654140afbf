"""What `analyze` says about a clip's props (a ball): contact frames, the launch, and trajectory errors.

- Contact: a frame where the gap between the prop's sphere and some body shape (exact boxes, see
  `warpclean.kernels.props`) is at most `contact_m` (1 cm).
- Launch: the first frame whose forward-difference speed |p[t+1] - p[t]| * fps exceeds `launch_speed_m_s`, i.e.
  the last frame the ball is still where it was: the frame a real contact has to happen. The distance between the
  ball and the nearest foot shape there is what a phantom contact shows (the kick demo's is 10 cm on purpose).
- Landing: after the launch, the first frame the ball is back on the ground (its lowest point within
  `ground_m` of z = 0) after having been in the air; a ball that never leaves the ground "lands" where it ends.
  The landing point is the touchdown between that frame and the one before (`touchdown_point`: the ballistic arc
  through the last two frames in the air), not the ball's place at the frame: a ball rolls on after it touches
  down, up to a frame of travel (12 cm at 30 fps on the DeepMimic kick's record) beyond where it landed.
- `compare_props(refined, reference)`: per prop, the distance of the ball centres over the frames, the landing
  points' horizontal distance, and the refined clip's foot contact nearest the reference's launch (the phantom
  contact made real is a foot touching the ball within a frame or two of the recorded launch).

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
    ground_m: float = 0.01
    """The prop is on the ground when its lowest point is this close to z = 0 (or below), m."""
    gravity_m_s2: float = 9.81
    """What the touchdown between two frames is extrapolated with (the simulator's, -Z)."""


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


def on_ground(prop: Prop, ground_m: float = PropAnalysisConfig.ground_m) -> np.ndarray:
    """[T] bool: the prop's lowest point within `ground_m` of z = 0 (or below)."""
    return prop.pos_w[:, 2] - prop.radius <= ground_m


def landing_frame(prop: Prop, after: int | None, ground_m: float = PropAnalysisConfig.ground_m) -> int | None:
    """First frame after `after` where the prop is back on the ground having been in the air since; the last
    frame if it never leaves the ground; None without a launch."""
    if after is None:
        return None
    grounded = on_ground(prop, ground_m)
    airborne = np.flatnonzero(~grounded[after:]) + after
    if airborne.size == 0:
        return prop.frames - 1
    back = np.flatnonzero(grounded[airborne[0]:]) + airborne[0]
    return int(back[0]) if back.size else prop.frames - 1


def touchdown_point(prop: Prop, land: int | None, fps: float, ground_m: float = PropAnalysisConfig.ground_m,
                    gravity: float = PropAnalysisConfig.gravity_m_s2) -> np.ndarray | None:
    """Where the prop's lowest point reaches z = 0 on its way down to frame `land` (`landing_frame`), m [3].

    From frame land-1 on the ballistic arc whose velocity the frames land-2 and land-1 give (both in the air, so no
    contact in that difference): v = (p[land-1] - p[land-2]) * fps, less g/(2 fps) vertically (that difference is the
    velocity half a frame earlier), and the time t at which z - radius reaches 0: within the frame before `land`, or
    within the one after where `land` still has the ball up to `ground_m` above the ground (t <= 2/fps). Exact for
    a flight without drag. The frame itself where there is no flight to extrapolate (a ball that never left the
    ground, or one frame in the air), None without a landing."""
    if land is None:
        return None
    pos = prop.pos_w
    airborne = ~on_ground(prop, ground_m)
    if land < 2 or not (airborne[land - 1] and airborne[land - 2]):
        return pos[land].copy()
    dt = 1.0 / fps
    p1 = pos[land - 1]
    v = (p1 - pos[land - 2]) / dt - np.array([0.0, 0.0, 0.5 * gravity * dt])
    h = p1[2] - prop.radius  # > ground_m >= 0
    # h + v_z t - g t^2 / 2 = 0, the positive root (h > 0 gives one)
    t = (v[2] + np.sqrt(v[2] * v[2] + 2.0 * gravity * h)) / gravity
    t = min(max(t, 0.0), 2.0 * dt)
    return p1 + v * t - np.array([0.0, 0.0, 0.5 * gravity * t * t])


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
    """Gap [T, S] (m) between the prop and every shape of `dev` (a `sim.shapes.DeviceShapes`), on device."""
    t = prop.frames
    out = wp.empty((t, dev.count), dtype=float, device=device)
    centre = wp.array(prop.pos_w.astype(np.float32), dtype=wp.vec3, device=device)
    wp.launch(props_k.prop_shape_distances, dim=(t, dev.count),
              inputs=[pos, rot, dev.layout, dev.struct, centre, float(prop.radius)],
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
        foot_gap = np.where(foot_shapes[None], gap, np.inf).min(axis=1) if foot_shapes.any() else None
        land = landing_frame(prop, launch, config.ground_m)
        touchdown = touchdown_point(prop, land, clip.fps, config.ground_m, config.gravity_m_s2)
        entries.append({
            "name": prop.name, "radius_m": float(prop.radius), "mass_kg": float(prop.mass),
            "friction": float(prop.friction), "restitution": float(prop.restitution),
            "contact_threshold_m": config.contact_m,
            "contact_frames": [int(f) for f in np.flatnonzero(nearest <= config.contact_m)],
            "launch_speed_threshold_m_s": config.launch_speed_m_s, "launch_frame": launch,
            "launch_foot": foot, "foot_distance_at_launch_m": foot_d,
            "foot_contact_frames": ([] if foot_gap is None
                                    else [int(f) for f in np.flatnonzero(foot_gap <= config.contact_m)]),
            "landing_frame": land, "landing_point_m": None if touchdown is None else [round(float(x), 6)
                                                                                      for x in touchdown],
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


def landing_error(refined: Prop, reference: Prop, fps: float,
                  config: PropAnalysisConfig = PropAnalysisConfig()) -> float:
    """Horizontal distance (m) between the two props' touchdowns after their launches (`touchdown_point`); a prop
    that is never launched (a missed kick) lands where it ends, so a ball left at rest is as far off as it is from
    the recorded touchdown."""
    points = []
    for prop in (refined, reference):
        land = landing_frame(prop, launch_frame(prop, fps, config.launch_speed_m_s), config.ground_m)
        points.append(prop.pos_w[-1] if land is None
                      else touchdown_point(prop, land, fps, config.ground_m, config.gravity_m_s2))
    return float(np.linalg.norm((points[0] - points[1])[:2]))


def comparison_text(row: dict) -> str:
    """One `compare_props` row as text: trajectory error, landing point distance, foot contact offset."""
    land = "n/a" if row["landing_error_m"] is None else f"{row['landing_error_m'] * 100:.1f} cm"
    off = row["foot_contact_offset_frames"]
    contact = "none" if off is None else f"{off:+d} frames from its launch (frame {row['reference_launch_frame']})"
    return (f"trajectory mean {row['mean_m'] * 100:.1f} cm, max {row['max_m'] * 100:.1f} cm; landing {land} away; "
            f"foot contact {contact}")


def compare_props(refined: list[dict], reference: list[dict], refined_props: list[Prop],
                  reference_props: list[Prop]) -> list[dict]:
    """Refined props against the reference's, matched by name: trajectory error, landing point distance
    (horizontal, m) and the refined foot contact nearest the reference's launch frame (offset in frames).

    refined, reference: the "props" entries of both analyses (`analyze_props`); *_props: the props themselves.
    """
    out = []
    by_name = {e["name"]: (e, p) for e, p in zip(refined, refined_props)}
    for ref_e, ref_p in zip(reference, reference_props):
        if ref_e["name"] not in by_name:
            continue
        e, p = by_name[ref_e["name"]]
        row = prop_trajectory_error(p, ref_p)
        landing = None
        if e["landing_point_m"] is not None and ref_e["landing_point_m"] is not None:
            landing = float(np.linalg.norm(np.subtract(e["landing_point_m"], ref_e["landing_point_m"])[:2]))
        contact, offset = None, None
        launch = ref_e["launch_frame"]
        if launch is not None and e["foot_contact_frames"]:
            frames = np.asarray(e["foot_contact_frames"])
            contact = int(frames[np.argmin(np.abs(frames - launch))])
            offset = contact - launch
        row.update(landing_error_m=landing, reference_launch_frame=launch, foot_contact_nearest_launch=contact,
                   foot_contact_offset_frames=offset)
        out.append(row)
    return out
