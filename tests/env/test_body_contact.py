"""SimCfg.body_contact_timeconst and body_friction: body-body contacts (self and between characters) get the
configured MuJoCo solref and friction, contacts with the ground keep theirs, read from the contacts MuJoCo C and
mujoco-warp made."""

import numpy as np
import pytest

from warpclean.env.config import SimCfg
from warpclean.env.scene import build_scene

DEFAULT_SOLREF = (0.02, 1.0)  # Newton's shape material ke 2500, kd 100


def body_and_ground_contacts(mujoco_c=True, **sim):
    """(body-body, ground) contacts as (solref [n, 2], sliding friction [n]) after a few physics steps of two
    characters whose rest poses overlap (0.3 m apart), from MuJoCo C's or mujoco-warp's contact list."""
    # a 0.1 m contact gap records the feet's pairs with the ground before they touch (two control steps in),
    # and a recorded contact carries its solref and friction whether or not it is active
    scene = build_scene(1, 2, SimCfg(use_mujoco_cpu=mujoco_c, contact_gap=0.1, **sim), device="cpu", spacing=0.3)
    for _ in range(2):
        scene.simulate()
    if mujoco_c:
        m, d = scene.solver.mj_model, scene.solver.mj_data
        geom, solref, friction, geom_type = (d.contact.geom[: d.ncon], d.contact.solref[: d.ncon],
                                             d.contact.friction[: d.ncon, 0], m.geom_type)
    else:
        m, d = scene.solver.mjw_model, scene.solver.mjw_data
        n = int(d.nacon.numpy()[0])
        geom, solref, geom_type = d.contact.geom.numpy()[:n], d.contact.solref.numpy()[:n], m.geom_type.numpy()
        friction = d.contact.friction.numpy()[:n, 0]
    plane = geom_type == 0  # mjGEOM_PLANE: the ground
    on_ground = plane[geom[:, 0]] | plane[geom[:, 1]]
    assert on_ground.any() and (~on_ground).any(), "the scene should make both kinds of contact"
    return (solref[~on_ground], friction[~on_ground]), (solref[on_ground], friction[on_ground])


def contact_solrefs(timeconst, mujoco_c=True):
    """(solref of body-body contacts, solref of ground contacts)."""
    body, ground = body_and_ground_contacts(mujoco_c, body_contact_timeconst=timeconst)
    return body[0], ground[0]


# mujoco-warp on a CPU: over a second a scene, the first one of the run about 2.5 s
BACKENDS = pytest.mark.parametrize("mujoco_c", [True, pytest.param(False, marks=pytest.mark.slow)],
                                   ids=["mujoco_c", "mujoco_warp"])


@BACKENDS
def test_none_keeps_newtons_contacts(mujoco_c):
    body, ground = contact_solrefs(None, mujoco_c)
    np.testing.assert_allclose(body, np.broadcast_to(DEFAULT_SOLREF, body.shape), rtol=1e-6)
    np.testing.assert_allclose(ground, np.broadcast_to(DEFAULT_SOLREF, ground.shape), rtol=1e-6)


@BACKENDS
def test_stiffer_body_contacts_leave_the_ground_alone(mujoco_c):
    assert SimCfg().body_contact_timeconst == 0.01  # the default
    body, ground = contact_solrefs(0.01, mujoco_c)
    np.testing.assert_allclose(body, np.broadcast_to((0.01, 1.0), body.shape), rtol=1e-5)
    # solmix 1e-3 against the ground's 1.0: 99.9% of the ground's time constant
    np.testing.assert_allclose(ground[:, 0], 0.02, atol=2e-5)
    np.testing.assert_allclose(ground[:, 1], 1.0, rtol=1e-5)


def test_nonpositive_timeconst_is_refused():
    with pytest.raises(ValueError, match="body_contact_timeconst"):
        build_scene(1, 1, SimCfg(use_mujoco_cpu=True, body_contact_timeconst=0.0), device="cpu")


@BACKENDS
def test_body_friction_changes_body_contacts_and_leaves_the_ground_alone(mujoco_c):
    (_, body), (_, ground) = body_and_ground_contacts(mujoco_c)
    np.testing.assert_allclose(np.concatenate([body, ground]), 1.0, rtol=1e-6)  # SimCfg.friction everywhere
    (_, body), (_, ground) = body_and_ground_contacts(mujoco_c, body_friction=0.3)
    np.testing.assert_allclose(body, 0.3, rtol=1e-6)
    np.testing.assert_allclose(ground, 1.0, rtol=1e-6)  # MuJoCo takes the larger: the ground's
    with pytest.raises(ValueError, match="body_friction"):
        build_scene(1, 1, SimCfg(use_mujoco_cpu=True, body_friction=-1.0), device="cpu")
