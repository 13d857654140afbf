"""A kicked ball put into a clip: placement, launch physics, the recorded flight against the simulator's ball, and
the command's bad input."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from warpclean import InputError
from warpclean.analysis.artifacts import analyze
from warpclean.cli import main
from warpclean.demos.step_reach import make_demo_clip
from warpclean.demos.kick import make_kick_clip
from warpclean.io.usd_clip import load_clip, save_clip
from warpclean.edit.kicked_ball import (
    GRAVITY,
    KickedBallCfg,
    add_kicked_ball,
    ball_flight,
    find_strike_frame,
    launch_velocity,
    lowest_point,
)
from warpclean.kinematics import body_transforms

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


@pytest.fixture(scope="module")
def kick():
    return make_kick_clip()


def test_launch_velocity_is_a_normal_impact():
    cfg = KickedBallCfg(strike_restitution=0.5, mass=0.5, loft_deg=30.0)
    v = launch_velocity(np.array([0.0, 3.0, 4.0]), 4.5, cfg)  # |v_foot| = 5, heading +Y
    speed = 1.5 * 4.5 / 5.0 * 5.0
    np.testing.assert_allclose(v, speed * np.array([0.0, np.cos(np.radians(30)), np.sin(np.radians(30))]), atol=1e-12)


def test_launch_follows_the_foot_by_default():
    """Without a loft the ball leaves along the foot's travel; a foot moving down drives it along the ground."""
    cfg = KickedBallCfg(strike_restitution=0.5, mass=0.5)
    up = np.array([3.0, 0.0, 1.0])
    v = launch_velocity(up, 4.5, cfg)
    np.testing.assert_allclose(v, 1.5 * 4.5 / 5.0 * up, atol=1e-12)
    down = launch_velocity(np.array([0.0, -2.0, -1.0]), 4.5, cfg)
    np.testing.assert_allclose(down, [0.0, -1.35 * np.sqrt(5.0), 0.0], atol=1e-12)


@pytest.mark.parametrize("speed", [1.5, 6.0])
def test_strike_restitution_is_the_simulators(speed):
    """The foot's box (the striking leg's mass) flies head-on into the ball at rest in Newton (the training scene's
    solver, contact settings and rate, no gravity; `benchmarks/measure_strike_restitution.py`): the ball leaves at
    the speed `launch_velocity` gives with the default strike restitution (e^-2), not with the ball's own 0.6,
    which SolverMuJoCo ignores."""
    from measure_strike_restitution import strike

    from warpclean.env.config import SimCfg

    kick_cfg, mass = KickedBallCfg(), 4.1
    v_ball, _ = strike(speed, mass, SimCfg(), kick_cfg)
    expected = launch_velocity(np.array([speed, 0.0, 0.0]), mass, kick_cfg)[0]
    assert v_ball == pytest.approx(expected, rel=0.05)  # measured e 0.10-0.14 over 1-8 m/s
    nominal = launch_velocity(np.array([speed, 0.0, 0.0]), mass, KickedBallCfg(strike_restitution=0.6))[0]
    assert v_ball < 0.75 * nominal


def test_strike_frame_is_where_the_foot_can_get_under_the_ball():
    """The fastest frame while the foot's lowest point is below a ball's centre; faster frames higher up are not
    strikes (a foot over the ball's equator drives it into the ground)."""
    cfg = KickedBallCfg()
    x = np.cumsum([0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4])  # speeding up
    pos = np.stack([x, np.zeros(7), np.full(7, 0.1)], axis=1)
    low = np.array([0.0, 0.02, 0.05, 0.08, 0.12, 0.2, 0.3])
    v = np.linalg.norm(np.gradient(pos, axis=0)[:, :2] * 30.0, axis=1)
    assert find_strike_frame(pos, low, 30.0, cfg) == 3
    assert v[4] > v[3]
    assert find_strike_frame(pos, np.full(7, 0.2), 30.0, cfg) is None


def test_lowest_point_of_a_tilted_foot_box(kick):
    """The foot box's lowest corner, against the corners rotated by hand in float64."""
    motion = kick.characters[0]
    body = motion.character.body_index("right_foot")
    pos, rot = body_transforms(motion, "cpu")
    (shape,) = motion.character.bodies[body].shapes
    low = lowest_point(motion, pos, rot, body)
    rng = np.random.default_rng(0)
    for t in rng.choice(kick.frames, 5, replace=False):
        x, y, z, w = rot[t, body]
        m = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        corners = [np.add(shape.p0, np.multiply((sx, sy, sz), shape.half_extents))
                   for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        assert low[t] == pytest.approx(min((pos[t, body] + m @ c)[2] for c in corners), abs=1e-9)


def test_flight_is_ballistic_then_rolls():
    rest, v0, fps = np.array([1.0, 2.0, 0.11]), np.array([2.0, -1.0, 2.0]), 30.0
    pos, landed, touchdown = ball_flight(rest, 5, v0, 60, fps, roll_speed_ratio=0.5)
    assert (pos[:6] == rest).all()
    t = (8 - 5) / fps
    np.testing.assert_allclose(pos[8], rest + v0 * t + [0.0, 0.0, -0.5 * GRAVITY * t * t])
    t_land = 2 * v0[2] / GRAVITY
    assert landed == 5 + int(np.ceil(t_land * fps))
    np.testing.assert_allclose(touchdown, rest + v0 * t_land * [1, 1, 0])
    np.testing.assert_allclose(pos[-1] - pos[-2], 0.5 * np.array([2.0, -1.0, 0.0]) / fps, atol=1e-12)


def test_kick_demo_ball_is_within_reach_of_its_foot(kick):
    """The demo's recorded launch is what its foot can give the ball; the analysis finds the record's launch and
    touchdown, and the foot is 10 cm short of the ball at the launch."""
    k = kick.meta["kick"]
    v_foot, v_ball = np.linalg.norm(k["foot_velocity_m_s"]), np.linalg.norm(k["launch_velocity_m_s"])
    assert 1.0 < v_ball / v_foot < 1.6  # (1 + e) M / (M + m) with e = 0.6
    (entry,) = analyze(kick, "cpu").props
    assert entry["launch_frame"] == k["launch_frame"] and entry["landing_frame"] == k["landing_frame"]
    assert entry["foot_distance_at_launch_m"] == pytest.approx(k["foot_gap_m"], abs=1e-3)
    np.testing.assert_allclose(entry["landing_point_m"], k["landing_point_m"], atol=1e-5)  # the touchdown itself


def test_recorded_flight_is_what_the_simulator_does(kick):
    """The demo ball launched alone in Newton (the training scene's ball, solver and rate) with the recorded launch
    velocity: it touches down where the record does and rolls at the record's speed."""
    import newton

    from warpclean.env.config import SimCfg
    from warpclean.env.scene import add_prop_body, build_solver

    ball, k, cfg = kick.props[0], kick.meta["kick"], SimCfg()
    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    _, c, d = add_prop_body(builder, ball)
    builder.default_shape_cfg.mu = cfg.friction
    builder.add_ground_plane()
    model = builder.finalize(device="cpu")
    solver = build_solver(model, cfg, mujoco_c=True)
    s0, s1, control = model.state(), model.state(), model.control()
    q, qd = s0.joint_q.numpy(), s0.joint_qd.numpy()
    launch = k["launch_frame"]
    q[c:c + 3] = ball.pos_w[launch]
    qd[d:d + 3] = k["launch_velocity_m_s"]
    s0.joint_q.assign(q)
    s0.joint_qd.assign(qd)
    newton.eval_fk(model, s0.joint_q, s0.joint_qd, s0)
    sim = [ball.pos_w[launch]]
    for _ in range(launch, kick.frames - 1):
        for _ in range(cfg.substeps):
            s0.clear_forces()
            solver.step(s0, s1, control, None, cfg.physics_dt)
            s0, s1 = s1, s0
        sim.append(s0.body_q.numpy()[0, :3].astype(np.float64))
    sim = np.array(sim)
    rec = ball.pos_w[launch:]
    landed = k["landing_frame"] - launch
    np.testing.assert_allclose(sim[:landed - 1], rec[:landed - 1], atol=0.01)  # the arc
    np.testing.assert_allclose(sim[landed + 3:, 2], rec[landed + 3:, 2], atol=0.005)  # no bounce
    sim_roll = (sim[-1, 0] - sim[-11, 0]) * kick.fps / 10
    rec_roll = (rec[-1, 0] - rec[-11, 0]) * kick.fps / 10
    assert sim_roll == pytest.approx(rec_roll, rel=0.03)
    assert abs(sim[-1, 0] - rec[-1, 0]) < 0.15  # after 1.7 s of rolling


def test_kick_ball_command_and_bad_input(tmp_path, capsys):
    kick_clip = make_kick_clip()
    bare = kick_clip.copy()
    bare.props, bare.meta = [], {}
    src = save_clip(bare, tmp_path / "kick_no_ball.usda")
    before = src.read_bytes()
    out = tmp_path / "kick.usda"
    assert main(["kick-ball", str(src), "-o", str(out), "--flight", "impact", "--loft-deg", "25",  # the demo's
                 "--strike-restitution", "0.6"]) == 0
    said = capsys.readouterr().out
    assert "ball struck by Performer's right_foot" in said and "touching down at frame 36" in said
    assert src.read_bytes() == before  # the input is never modified
    got = load_clip(out)
    (ball,) = got.props
    assert ball.radius == pytest.approx(0.11) and ball.mass == pytest.approx(0.43)
    assert got.meta["kick"]["launch_frame"] == 27  # the swing's fastest frame is the demo's launch
    np.testing.assert_allclose(ball.pos_w, kick_clip.props[0].pos_w, atol=1e-5)

    rolled = tmp_path / "kick_rolled.usda"  # the foot moving down at frame 25: a ball sent along the ground
    assert main(["kick-ball", str(src), "-o", str(rolled), "--flight", "impact", "--frame", "25"]) == 0
    assert "rolling along the ground" in capsys.readouterr().out
    assert load_clip(rolled).meta["kick"]["launch_velocity_m_s"][2] == 0.0

    soft = tmp_path / "kick_soft.usda"  # at the default, the simulator's restitution: the same flight, slower
    assert main(["kick-ball", str(src), "-o", str(soft), "--flight", "impact", "--loft-deg", "25"]) == 0
    capsys.readouterr()
    k_soft, k_demo = load_clip(soft).meta["kick"], kick_clip.meta["kick"]
    ratio = np.linalg.norm(k_soft["launch_velocity_m_s"]) / np.linalg.norm(k_demo["launch_velocity_m_s"])
    assert ratio == pytest.approx((1 + np.exp(-2.0)) / 1.6, rel=1e-3)

    standing = save_clip(make_demo_clip(), tmp_path / "demo.usda")
    for argv, words in (([str(standing), "-o", str(tmp_path / "a.usda"), "--foot", "tail"], "no body 'tail'"),
                        ([str(standing), "-o", str(tmp_path / "b.usda"), "--frame", "30"], "slower than a kick"),
                        ([str(src), "-o", str(tmp_path / "c.usda"), "--frame", "5000"], "outside the clip"),
                        ([str(src), "-o", str(tmp_path / "d.usda"), "--mass", "0"], "positive radius and mass"),
                        ([str(src), "-o", str(tmp_path / "g.usda"), "--gap=-0.1"], "gap must be >= 0"),
                        ([str(src), "-o", str(tmp_path / "h.usda"), "--flight", "impact", "--strike-restitution", "2"],
                         "in [0, 1]"),
                        ([str(src), "-o", str(tmp_path / "i.usda"), "--loft-deg", "20"], "for --flight impact"),
                        ([str(tmp_path / "missing.usda"), "-o", str(tmp_path / "e.usda")], "missing.usda")):
        assert main(["kick-ball", *argv]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1
        assert not (tmp_path / argv[2].rsplit("/", 1)[-1]).exists()


def test_a_second_ball_is_refused(kick):
    with pytest.raises(InputError, match="already has a prop"):
        add_kicked_ball(kick, KickedBallCfg())
