"""SimCfg.contact_gap: MuJoCo records pairs within the gap as inactive contacts that its solver ignores. The
default 0 records only touching pairs and leaves the motion as Newton's 0.1 m gap makes it, to the bit."""

import newton
import numpy as np
import pytest

from warpclean.clip import Prop
from warpclean.env.config import SimCfg
from warpclean.env.scene import build_scene

# mujoco-warp on a CPU: over a second a scene, the first one of the run about 2.5 s
BACKENDS = pytest.mark.parametrize("mujoco_c", [True, pytest.param(False, marks=pytest.mark.slow)],
                                   ids=["mujoco_c", "mujoco_warp"])


def run(gap, mujoco_c, control_steps=6):
    """Two characters whose rest poses overlap (0.3 m apart) dropped on the ground: (body_q after the steps,
    distances of the contacts MuJoCo recorded at the end)."""
    scene = build_scene(1, 2, SimCfg(use_mujoco_cpu=mujoco_c, contact_gap=gap), device="cpu", spacing=0.3)
    for _ in range(control_steps):
        scene.simulate()
    if mujoco_c:
        d = scene.solver.mj_data
        dist = np.array(d.contact.dist[: d.ncon])
    else:
        d = scene.solver.mjw_data
        dist = d.contact.dist.numpy()[: int(d.nacon.numpy()[0])]
    return scene.state_0.body_q.numpy(), dist


def test_the_default_gap_reaches_every_shape():
    """Characters, the ground and a prop."""
    assert SimCfg().contact_gap == 0.0
    ball = Prop("ball", 0.11, 0.43, np.zeros((2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)))
    scene = build_scene(2, 2, SimCfg(), device="cpu", spacing=0.3, props=[ball])
    np.testing.assert_array_equal(scene.model.shape_gap.numpy(), 0.0)
    kept = build_scene(1, 1, SimCfg(contact_gap=None), device="cpu")
    np.testing.assert_allclose(kept.model.shape_gap.numpy(), newton.ModelBuilder().rigid_gap)


@BACKENDS
def test_no_gap_records_only_touching_pairs_and_moves_the_same(mujoco_c):
    q_newton, dist_newton = run(None, mujoco_c)
    q_zero, dist_zero = run(0.0, mujoco_c)
    # Newton's gap records pairs up to 0.1 m apart; without it only pairs in contact are recorded
    assert (dist_newton > 0.01).sum() > 0
    assert len(dist_zero) > 0 and (dist_zero <= 1e-6).all()
    assert len(dist_zero) < len(dist_newton)
    # the solver saw the same active contacts: the same motion
    np.testing.assert_array_equal(q_zero, q_newton)


def test_a_negative_gap_is_refused():
    with pytest.raises(ValueError, match="contact_gap"):
        build_scene(1, 1, SimCfg(contact_gap=-0.01), device="cpu")
