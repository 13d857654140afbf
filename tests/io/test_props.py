"""Props in clips: the USD format, CSV/USD import, resampling, the kick demo, prop analysis, the review ball."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import warp as wp
from pxr import Sdf, Usd, UsdGeom, UsdPhysics, UsdShade

from warpclean import HUMANOID, InputError, quat
from warpclean.analysis.artifacts import analyze
from warpclean.analysis.props import (compare_props, landing_error, landing_frame, launch_frame,
                                      prop_trajectory_error, sphere_shape_distance_np, touchdown_point)
from warpclean.cli import main
from warpclean.clip import CharacterMotion, Clip, Prop
from warpclean.demos.step_reach import make_demo_clip
from warpclean.demos.kick import make_kick_clip
from warpclean.retime import resample
from warpclean.io.importers import export_bvh
from warpclean.io.props import load_prop
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.kernels import ground as ground_k
from warpclean.kernels import props as props_k
from warpclean.kernels.pose_layout import pose_layout
from warpclean.kernels.shapes import shape_arrays


@pytest.fixture(scope="module")
def kick() -> Clip:
    return make_kick_clip()


def random_prop(rng, frames: int, name: str = "Ball") -> Prop:
    return Prop(name, 0.11, 0.43, rng.normal(size=(frames, 3)) * 2.0, quat.normalize(rng.normal(size=(frames, 4))),
                0.7, 0.35)


def tpose_clip(frames: int) -> Clip:
    motion = CharacterMotion("Performer", np.tile([0.0, 0.0, 1.0], (frames, 1)), quat.identity((frames,)),
                             quat.identity((frames, HUMANOID.body_count)))
    return Clip(30.0, [motion], name="tpose")


def snapshot(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------------------------------------------------- kernel


def test_prop_shape_distance_kernel_matches_numpy(device):
    """Random spheres against random capsules, spheres and boxes at random poses; float32 kernel vs float64, 2e-6 m.

    T frames of one character with S bodies, shape s on body s; the prop at a random centre per frame.
    """
    rng = np.random.default_rng(123)
    t, n = 16, 500
    body_pos = rng.uniform(-0.5, 0.5, (t, n, 3))
    body_rot = quat.normalize(rng.normal(size=(t, n, 4)))
    kind = rng.integers(0, 2, n).astype(np.int32)  # SHAPE_SEGMENT or SHAPE_BOX
    p0 = rng.uniform(-0.2, 0.2, (n, 3))
    p1 = np.where((rng.random(n) < 0.3)[:, None], p0, rng.uniform(-0.2, 0.2, (n, 3)))  # some spheres
    radius = rng.uniform(0.02, 0.1, n)
    half = np.where((kind == ground_k.SHAPE_BOX)[:, None], rng.uniform(0.01, 0.15, (n, 3)), 0.0)
    centre = rng.uniform(-0.3, 0.3, (t, 3))  # a mix of apart, touching and inside (box interiors included)
    ball_r = 0.11
    want = sphere_shape_distance_np(centre[:, None], ball_r, body_pos, body_rot, kind, p0, p1, radius, half)

    v3 = lambda x: wp.array(np.asarray(x, np.float32).reshape(-1, 3), dtype=wp.vec3, device=device)  # noqa: E731
    table = shape_arrays(np.zeros(n), np.arange(n), kind, p0, p1, radius, half, [0, n], device)
    out = wp.empty((t, n), dtype=float, device=device)
    wp.launch(props_k.prop_shape_distances, dim=(t, n),
              inputs=[v3(body_pos), wp.array(body_rot.reshape(-1, 4).astype(np.float32), dtype=wp.quat,
                                             device=device),
                      pose_layout([n], t, device), table, v3(centre), ball_r],
              outputs=[out], device=device)
    np.testing.assert_allclose(out.numpy(), want, atol=2e-6, rtol=0)
    box = kind == ground_k.SHAPE_BOX
    assert (want[:, box] < 0).any() and (want[:, box] > 0).any() and (want[:, ~box] < 0).any()


def test_box_distance_by_hand():
    """A ball in front of, above a corner of, and inside a unit-ish box: the numbers by hand."""
    half = np.array([0.1, 0.05, 0.02])
    args = (np.zeros(3), quat.identity(), np.array(ground_k.SHAPE_BOX), np.zeros(3), np.zeros(3), np.array(0.05),
            half)
    assert sphere_shape_distance_np(np.array([0.3, 0.0, 0.0]), 0.1, *args) == pytest.approx(0.1)
    corner = np.array([0.1 + 0.03, 0.05 + 0.04, 0.02])
    assert sphere_shape_distance_np(corner, 0.01, *args) == pytest.approx(0.05 - 0.01)
    assert sphere_shape_distance_np(np.array([0.0, 0.0, 0.01]), 0.01, *args) == pytest.approx(-0.01 - 0.01)


# ------------------------------------------------------------------------------------------------------ USD format


def test_usd_round_trip_of_props(tmp_path):
    rng = np.random.default_rng(123)
    clip = make_demo_clip()
    clip.props = [random_prop(rng, clip.frames), random_prop(rng, clip.frames, "Cone")]
    out = save_clip(clip, tmp_path / "props.usda")
    back = load_clip(out)
    assert [p.name for p in back.props] == ["Ball", "Cone"]
    for a, b in zip(clip.props, back.props):
        np.testing.assert_allclose(b.pos_w, a.pos_w, atol=1e-6, rtol=0)
        # same rotation up to sign
        assert np.abs(np.abs(np.sum(a.rot_w * b.rot_w, axis=1)) - 1.0).max() < 1e-6
        for k in ("radius", "mass", "friction", "restitution"):
            assert getattr(b, k) == pytest.approx(getattr(a, k), abs=1e-6)
    # the layout, read by pxr as any physics-aware tool would
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/Clip/Props/Ball")
    assert prim.IsA(UsdGeom.Sphere) and UsdGeom.Sphere(prim).GetRadiusAttr().Get() == pytest.approx(0.11)
    for api in (UsdPhysics.RigidBodyAPI, UsdPhysics.MassAPI, UsdPhysics.CollisionAPI):
        assert prim.HasAPI(api)
    mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial("physics")
    assert mat and UsdPhysics.MaterialAPI(mat.GetPrim()).GetRestitutionAttr().Get() == pytest.approx(0.35)
    ops = [op.GetOpName() for op in UsdGeom.Xformable(prim).GetOrderedXformOps()]
    assert ops == ["xformOp:translate", "xformOp:orient"]
    assert len(UsdGeom.Xformable(prim).GetTimeSamples()) == clip.frames
    assert len(back.characters) == 1  # the props are not read as characters


def test_resample_carries_props(kick):
    clip = kick.copy()
    rng = np.random.default_rng(123)
    clip.props[0].rot_w = quat.normalize(rng.normal(size=(clip.frames, 4)))
    out = resample(clip, 60.0)
    p, q = clip.props[0], out.props[0]
    assert q.frames == out.frames == 2 * clip.frames - 1
    np.testing.assert_allclose(q.pos_w[::2], p.pos_w, atol=1e-12)
    np.testing.assert_allclose(q.pos_w[1::2], 0.5 * (p.pos_w[:-1] + p.pos_w[1:]), atol=1e-12)
    np.testing.assert_allclose(q.rot_w[7], quat.slerp(p.rot_w[3], p.rot_w[4], 0.5), atol=1e-12)
    out.validate()


# -------------------------------------------------------------------------------------------------------- import


def write_csv(path: Path, rows, header="time_s,x,y,z") -> Path:
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def test_csv_prop_resampled_and_held(tmp_path):
    times = np.array([0.5, 1.0, 1.25, 2.0])
    xyz = np.array([[0.0, 0.0, 0.11], [1.0, 0.0, 0.5], [1.5, 0.2, 0.4], [3.0, 0.2, 0.11]])
    csv = write_csv(tmp_path / "ball.csv", np.column_stack([times, xyz]))
    prop = load_prop(csv, 30.0, 90, radius=0.11, mass=0.43)
    t = np.arange(90) / 30.0
    want = np.stack([np.interp(t, times, xyz[:, i]) for i in range(3)], axis=1)
    np.testing.assert_allclose(prop.pos_w, want, atol=1e-12)
    assert (prop.pos_w[:15] == xyz[0]).all() and (prop.pos_w[60:] == xyz[-1]).all()  # held outside 0.5..2 s
    assert prop.name == "Ball" and prop.radius == 0.11 and np.allclose(prop.rot_w, quat.identity())


def test_y_up_usd_prop_is_turned_to_z_up(tmp_path):
    """A ball from a Y-up stage (Maya's and Blender's default) in centimetres: height on Y comes back on Z, in m."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "ball_yup.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(24.0)
    ball = UsdGeom.Sphere.Define(stage, "/Ball")
    ball.CreateRadiusAttr(11.0)
    UsdPhysics.RigidBodyAPI.Apply(ball.GetPrim())
    UsdPhysics.MassAPI.Apply(ball.GetPrim()).CreateMassAttr(0.43)
    op = ball.AddTranslateOp()
    yup = {0: (0.0, 11.0, 0.0), 24: (200.0, 61.0, -30.0)}  # x forward, y up, z towards the viewer
    for t, v in yup.items():
        op.Set(v, t)
    stage.Save()
    prop = load_prop(tmp_path / "ball_yup.usda", 24.0, 25)
    # Y up -> Z up by +90 deg about X: (x, y, z) -> (x, -z, y)
    for t, (x, y, z) in yup.items():
        np.testing.assert_allclose(prop.pos_w[t], np.array([x, -z, y]) * 0.01, atol=1e-6)
    assert prop.radius == pytest.approx(0.11)


@pytest.fixture()
def motion_bvh(tmp_path) -> Path:
    return export_bvh(make_demo_clip(), tmp_path / "demo.bvh")


def test_cli_import_with_csv_and_usd_props(tmp_path, motion_bvh, kick, capsys):
    csv = write_csv(tmp_path / "ball.csv", [[0.0, 0.4, -0.1, 0.11], [1.0, 2.0, -0.1, 1.0]])
    out = tmp_path / "with_ball.usda"
    assert main(["import", str(motion_bvh), "-o", str(out), "--prop", str(csv), "--prop-radius", "0.12",
                 "--prop-mass", "0.5", "--prop-name", "Football"]) == 0
    clip = load_clip(out)
    (p,) = clip.props
    assert (p.name, p.radius) == ("Football", pytest.approx(0.12)) and p.mass == pytest.approx(0.5)
    np.testing.assert_allclose(p.pos_w[15], [1.2, -0.1, 0.555], atol=1e-6)
    # a USD prop (the kick demo's ball) comes across with its radius, mass, material and whole trajectory
    kick_usd = save_clip(kick, tmp_path / "kick.usda")
    out2 = tmp_path / "with_kick_ball.usda"
    assert main(["import", str(motion_bvh), "-o", str(out2), "--prop", str(kick_usd)]) == 0
    (q,) = load_clip(out2).props
    ref = kick.props[0]
    n = min(kick.frames, q.frames)
    np.testing.assert_allclose(q.pos_w[:n], ref.pos_w[:n], atol=1e-6)
    assert (q.pos_w[n:] == ref.pos_w[-1]).all()  # the demo clip is longer than the kick: the end is held
    assert (q.name, q.radius, q.restitution) == ("Ball", pytest.approx(0.11), pytest.approx(0.6))
    err = prop_trajectory_error(q, ref)
    assert err["max_m"] < 1e-6 and err["frames"] == n


BAD_PROPS = {
    # case: (CSV rows or None for a USD case, extra CLI args, words in the message)
    "no_mass": ([[0.0, 0, 0, 0.11]], ["--prop-radius", "0.11"], "--prop-mass"),
    "no_radius": ([[0.0, 0, 0, 0.11]], ["--prop-mass", "0.4"], "--prop-radius"),
    "nan": ([[0.0, 0, 0, 0.11], [0.5, "nan", 0, 0.2]], ["--prop-radius", "0.11", "--prop-mass", "0.4"], "line 3"),
    "zero_mass": ([[0.0, 0, 0, 0.11]], ["--prop-radius", "0.11", "--prop-mass", "0"], "positive"),
    "header": ([[0.0, 0, 0]], ["--prop-radius", "0.11", "--prop-mass", "0.4"], "header"),
    "usd_no_mass": (None, [], "no mass"),
    "usd_nan": (None, [], "non-finite"),
}


@pytest.mark.parametrize("case", list(BAD_PROPS))
def test_bad_prop_input_one_line_exit_2_nothing_written(tmp_path, motion_bvh, kick, capsys, case):
    rows, extra, words = BAD_PROPS[case]
    if rows is None:
        src = save_clip(kick, tmp_path / "kick.usda")
        layer = Sdf.Layer.FindOrOpen(str(src))
        if case == "usd_no_mass":
            spec = layer.GetPrimAtPath("/Clip/Props/Ball")
            spec.RemoveProperty(spec.properties["physics:mass"])
        else:
            layer.SetTimeSample(Sdf.Path("/Clip/Props/Ball.xformOp:translate"), 40.0, (float("nan"), 0.0, 0.0))
        layer.Save()
        with pytest.raises(InputError, match=words):  # the clip itself is refused too
            load_clip(src)
    else:
        src = write_csv(tmp_path / "ball.csv", rows, "time_s,x,y" if case == "header" else "time_s,x,y,z")
    before = snapshot(tmp_path)
    capsys.readouterr()
    out = tmp_path / "out.usda"
    assert main(["import", str(motion_bvh), "-o", str(out), "--prop", str(src), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and src.name in err, err
    assert snapshot(tmp_path) == before


def test_save_refuses_bad_props(tmp_path, kick):
    clip = kick.copy()
    clip.props[0].mass = 0.0
    with pytest.raises(InputError, match="radius and mass"):
        save_clip(clip, tmp_path / "k.usda")
    clip = kick.copy()
    clip.props[0].pos_w[5, 1] = np.nan
    with pytest.raises(InputError, match="non-finite trajectory at frame 5"):
        save_clip(clip, tmp_path / "k.usda")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------------------------- analysis


def test_kick_demo_launch_is_ten_centimetres_short(kick):
    ball = kick.props[0]
    report = analyze(kick, "cpu")
    (entry,) = report.to_json()["props"]
    assert entry["launch_frame"] == kick.meta["kick"]["launch_frame"]
    assert entry["launch_foot"] == ["Performer", "right_foot"]
    assert entry["foot_distance_at_launch_m"] == pytest.approx(0.10, abs=0.01)
    assert entry["contact_frames"] == []  # phantom: nothing ever touches the ball
    launch = entry["launch_frame"]
    assert (ball.pos_w[:launch + 1] == ball.pos_w[0]).all() and ball.pos_w[0, 2] == pytest.approx(ball.radius)
    assert ball.pos_w[launch + 4, 2] > ball.radius + 0.08  # in flight (launched at 3.3 m/s, 25 deg up)
    assert ball.pos_w[-1, 2] == pytest.approx(ball.radius) and ball.pos_w[-1, 0] > ball.pos_w[0, 0] + 2.0  # rolled on
    # the kick itself is clean: no self-penetration, feet on (not through) the ground
    assert report.summary.self_penetration_frames == 0 and report.summary.ground_penetration_mm == 0.0


def test_contact_frames_hand_made():
    """The T-pose with a ball at set gaps from the right hand's sphere (frames 0-5) and the right foot's box
    (frames 6-11): contact where the gap <= 1 cm."""
    gaps = np.array([0.05, 0.011, 0.0099, 0.0, -0.02, 0.3, 0.2, 0.0101, 0.01, 0.003, -0.01, 0.05])
    clip = tpose_clip(gaps.size)
    r = 0.1
    rest = HUMANOID.rest_positions + np.array([0.0, 0.0, 1.0])
    hand = HUMANOID.body_index("right_hand")
    (hs,) = HUMANOID.bodies[hand].shapes
    hand_c = rest[hand] + np.asarray(hs.p0)
    foot = HUMANOID.body_index("right_foot")
    (fs,) = HUMANOID.bodies[foot].shapes
    foot_c = rest[foot] + np.asarray(fs.p0)
    pos = np.empty((gaps.size, 3))
    pos[:6] = hand_c + np.outer(hs.radius + r + gaps[:6], [0.0, -1.0, 0.0])  # out along the arm (right = -Y)
    pos[6:] = foot_c + np.outer(fs.half_extents[0] + r + gaps[6:], [1.0, 0.0, 0.0])  # ahead of the toes
    clip.props = [Prop("Ball", r, 0.4, pos, quat.identity((gaps.size,)))]
    (entry,) = analyze(clip, "cpu").props
    assert entry["contact_frames"] == [2, 3, 4, 8, 9, 10]
    np.testing.assert_allclose(entry["per_frame"]["distance_m"], gaps, atol=2e-6)


def test_analyze_json_has_props_entry(tmp_path, capsys):
    kick_p, demo_p = tmp_path / "kick.usda", tmp_path / "demo.usda"
    assert main(["demo", "--kick", "-o", str(kick_p)]) == 0
    assert main(["demo", "-o", str(demo_p)]) == 0
    assert main(["analyze", str(kick_p), "--json", str(tmp_path / "kick.json"), "--device", "cpu"]) == 0
    assert "prop Ball" in capsys.readouterr().out
    assert main(["analyze", str(demo_p), "--json", str(tmp_path / "demo.json"), "--device", "cpu"]) == 0
    kick_j = json.loads((tmp_path / "kick.json").read_text())
    assert json.loads((tmp_path / "demo.json").read_text())["props"] == []
    (entry,) = kick_j["props"]
    assert entry["name"] == "Ball" and abs(entry["foot_distance_at_launch_m"] - 0.10) <= 0.01
    assert len(entry["per_frame"]["distance_m"]) == kick_j["frames"]


def test_prop_trajectory_error():
    rng = np.random.default_rng(123)
    a = random_prop(rng, 20)
    b = a.copy()
    b.pos_w[7] += [0.0, 0.3, 0.4]
    err = prop_trajectory_error(b, a)
    assert err["max_m"] == pytest.approx(0.5) and err["mean_m"] == pytest.approx(0.5 / 20) and err["max_frame"] == 7


def test_landing_frame_by_hand():
    """On the ground until frame 3, in the air 4-6, back down at 7; one that never leaves the ground ends at rest."""
    r = 0.1
    z = np.array([r, r, r, r, 0.3, 0.5, 0.2, r + 0.005, r, r])
    pos = np.column_stack([np.arange(10) * 0.5, np.zeros(10), z])
    prop = Prop("Ball", r, 0.4, pos, quat.identity((10,)))
    assert landing_frame(prop, 3) == 7
    assert landing_frame(prop, None) is None
    rolling = Prop("Ball", r, 0.4, pos * [1.0, 1.0, 0.0] + [0.0, 0.0, r], quat.identity((10,)))
    assert landing_frame(rolling, 3) == 9


def _sampled_flight(rest, launch, v0, frames, fps, g=9.81, roll=5 / 7):
    """float64 reference: at rest until `launch`, then ballistic from `rest` with v0 until the lowest point reaches
    z = 0, then rolling at `roll` x the horizontal speed; sampled at fps. Returns positions and the touchdown."""
    r = rest[2]
    t_land = 2.0 * v0[2] / g
    touchdown = rest + v0 * t_land * [1.0, 1.0, 0.0]
    t = (np.arange(frames) - launch) / fps
    flight = rest + v0 * t[:, None] - np.outer(0.5 * g * t * t, [0.0, 0.0, 1.0])
    rolled = touchdown + np.outer(t - t_land, roll * v0 * [1.0, 1.0, 0.0])
    pos = np.where((t <= 0)[:, None], rest, np.where((t < t_land)[:, None], flight, rolled))
    pos[:, 2] = np.maximum(pos[:, 2], r)
    return pos, touchdown


def test_touchdown_point_against_float64_flights():
    """Random lofted balls at 24-120 fps: the landing point is the touchdown of the sampled flight to float
    precision, where the landing frame's own sample is up to a frame of rolling past it."""
    rng = np.random.default_rng(7)
    worst_sampled = 0.0
    for _ in range(50):
        fps = float(rng.choice([24.0, 30.0, 60.0, 120.0]))
        r = rng.uniform(0.05, 0.2)
        rest = np.array([*rng.uniform(-3, 3, 2), r])
        v0 = np.array([*rng.uniform(-6, 6, 2), rng.uniform(1.0, 5.0)])
        pos, touchdown = _sampled_flight(rest, 5, v0, 5 + int(2.5 * v0[2] / 9.81 * fps) + 10, fps)
        prop = Prop("Ball", r, 0.4, pos, quat.identity((pos.shape[0],)))
        land = landing_frame(prop, launch_frame(prop, fps))
        got = touchdown_point(prop, land, fps)
        np.testing.assert_allclose(got, touchdown, atol=1e-9)
        worst_sampled = max(worst_sampled, float(np.linalg.norm((pos[land] - touchdown)[:2])))
    assert worst_sampled > 0.05  # what the frame's sample alone would have read


def test_landing_error_between_touchdowns():
    """Where two flights touch down, horizontally; a ball never launched lands where it ends (at rest: where it was)."""
    fps = 30.0
    rest, v0 = np.array([1.0, 0.5, 0.11]), np.array([3.0, 0.4, 2.5])
    pos, touchdown = _sampled_flight(rest, 5, v0, 40, fps)
    record = Prop("Ball", 0.11, 0.4, pos, quat.identity((40,)))
    assert landing_error(record, record, fps) == 0.0
    shifted = Prop("Ball", 0.11, 0.4, pos + [0.18, -0.24, 0.0], quat.identity((40,)))
    assert landing_error(shifted, record, fps) == pytest.approx(0.3, abs=1e-9)
    unkicked = Prop("Ball", 0.11, 0.4, np.repeat(rest[None], 40, axis=0), quat.identity((40,)))
    assert landing_error(unkicked, record, fps) == pytest.approx(np.linalg.norm((touchdown - rest)[:2]), abs=1e-9)


def test_touchdown_point_without_a_flight_to_extrapolate():
    """A ball that never leaves the ground lands where it ends; one frame in the air gives that frame's sample."""
    r = 0.1
    flat = np.column_stack([np.arange(10) * 0.2, np.zeros(10), np.full(10, r)])
    rolling = Prop("Ball", r, 0.4, flat, quat.identity((10,)))
    assert (touchdown_point(rolling, landing_frame(rolling, 3), 30.0) == flat[9]).all()
    hop = flat.copy()
    hop[4, 2] = r + 0.05
    one = Prop("Ball", r, 0.4, hop, quat.identity((10,)))
    assert landing_frame(one, 3) == 5 and (touchdown_point(one, 5, 30.0) == hop[5]).all()
    assert touchdown_point(one, None, 30.0) is None


def test_kick_demo_landing_matches_its_record(kick):
    (entry,) = analyze(kick, "cpu").props
    rec = kick.meta["kick"]
    assert entry["landing_frame"] == rec["landing_frame"]
    # the touchdown between two frames, not the ball's place a frame of rolling on (`touchdown_point`)
    np.testing.assert_allclose(entry["landing_point_m"], rec["landing_point_m"], atol=1e-5)
    assert entry["foot_contact_frames"] == []


def test_compare_props_landing_and_contact(kick):
    """A refined ball launched 2 frames later and landing 30 cm further: the landing error and the offset of the
    foot contact (made by hand here) from the reference's launch."""
    (ref_e,) = analyze(kick, "cpu").props
    ball = kick.props[0]
    moved = ball.copy()
    moved.pos_w = ball.pos_w + np.where(np.arange(ball.frames)[:, None] >= ref_e["landing_frame"],
                                        [0.3, 0.0, 0.0], [0.0, 0.0, 0.0])
    e = dict(ref_e, foot_contact_frames=[ref_e["launch_frame"] + 2, ref_e["launch_frame"] + 3],
             landing_point_m=list(np.add(ref_e["landing_point_m"], [0.3, 0.0, 0.0])))
    (row,) = compare_props([e], [ref_e], [moved], [ball])
    assert row["landing_error_m"] == pytest.approx(0.3, abs=1e-5)
    assert row["foot_contact_offset_frames"] == 2 and row["reference_launch_frame"] == ref_e["launch_frame"]
    assert row["max_m"] == pytest.approx(0.3)
    (none,) = compare_props([dict(e, foot_contact_frames=[])], [ref_e], [moved], [ball])
    assert none["foot_contact_offset_frames"] is None


def test_analyze_against_reference(tmp_path, capsys):
    kick_p = tmp_path / "kick.usda"
    assert main(["demo", "--kick", "-o", str(kick_p)]) == 0
    out = tmp_path / "r.json"
    assert main(["analyze", str(kick_p), "--against", str(kick_p), "--json", str(out), "--device", "cpu"]) == 0
    assert "prop Ball vs reference" in capsys.readouterr().out
    (row,) = json.loads(out.read_text())["props_vs_reference"]
    assert row["max_m"] == 0.0 and row["landing_error_m"] == 0.0 and row["foot_contact_offset_frames"] is None
    assert main(["analyze", str(kick_p), "--against", str(tmp_path / "missing.usda"), "--device", "cpu"]) == 2


# --------------------------------------------------------------------------------------------------------- review


def test_review_stage_shows_the_ball(tmp_path, kick):
    from warpclean.review.stage import write_review_stage

    refined = kick.copy()
    refined.props[0].pos_w = refined.props[0].pos_w + [0.0, 0.0, 0.05]
    out = write_review_stage(kick, refined, tmp_path / "review.usda", layout="side", device="cpu")
    stage = Usd.Stage.Open(str(out))
    cache = UsdGeom.XformCache(Usd.TimeCode(40))
    side = float(Sdf.Layer.FindOrOpen(str(out)).customLayerData["warpclean"]["sideOffset_m"])
    for role, group, shift in (("raw", "Raw", [0.0, 0.0, 0.0]), ("refined", "Refined", [0.0, side, 0.05])):
        prim = stage.GetPrimAtPath(f"/Review/{group}/Ball_{role}")
        assert prim.IsA(UsdGeom.Sphere) and UsdGeom.Sphere(prim).GetRadiusAttr().Get() == pytest.approx(0.11)
        p = np.array(cache.GetLocalToWorldTransform(prim).ExtractTranslation())
        np.testing.assert_allclose(p, kick.props[0].pos_w[40] + shift, atol=1e-6)
        assert not prim.HasAPI(UsdPhysics.RigidBodyAPI)
