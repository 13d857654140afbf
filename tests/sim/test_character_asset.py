"""The character asset: authored from HUMANOID, loaded by Newton's add_usd as the reference MJCF, simulates.

Newton's `add_mjcf` of the reference `humanoid.xml` is the yardstick for counts, masses, inertias, rest pose and
limits; HUMANOID's own figures are the yardstick for what reaches the model's gains, torque limits and armature.
"""

from __future__ import annotations

import math
import subprocess
import sys

import newton
import numpy as np
import pytest
import warp as wp
from conftest import HUMANOID_MJCF, ROOT, needs_shared, skip_without_shared
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

from warpclean import quat
from warpclean.character import FIXED, HUMANOID, REVOLUTE, SPHERICAL
from warpclean.clip import CharacterMotion
from warpclean.errors import InputError
from warpclean.kinematics import body_transforms
from warpclean.paths import humanoid_asset
from warpclean.sim.character_model import add_character, standing_root_height
from warpclean.sim.usd_character import (SKELETON_PATH, body_mass_properties, body_path, build_stage, export_text,
                                     joint_path)

ASSET = humanoid_asset()
NB = HUMANOID.body_count


def _name(label: str) -> str:
    return label.rsplit("/", 1)[-1]


@pytest.fixture(scope="module")
def usd_model():
    builder = newton.ModelBuilder()
    idx = add_character(builder, ASSET)
    return builder, builder.finalize(device="cpu"), idx


@pytest.fixture(scope="module")
def mjcf_model():
    skip_without_shared(HUMANOID_MJCF)
    builder = newton.ModelBuilder()
    builder.add_mjcf(str(HUMANOID_MJCF))
    model = builder.finalize(device="cpu")
    names = [_name(label) for label in builder.body_label]
    body = np.array([names.index(b.name) for b in HUMANOID.bodies])
    # DOF of each HUMANOID joint in the MJCF model: the joint whose child is the body, from its qd start
    joint = [builder.joint_child.index(int(i)) for i in body]
    qd = np.concatenate([builder.joint_qd_start[joint[i]] + np.arange(HUMANOID.bodies[i].joint.dof_count)
                         for i in HUMANOID.actuated_joints])
    return builder, model, body, qd


def _per_dof(field: str) -> np.ndarray:
    """HUMANOID's figure per actuated DOF, in the order of CharacterIndices.target_qd."""
    out = []
    for i in HUMANOID.actuated_joints:
        j = HUMANOID.bodies[i].joint
        if field in ("lower", "upper"):
            out.extend(getattr(j, field))
        else:
            out.extend([getattr(j, field)] * j.dof_count)
    return np.array(out)


# --- against the reference MJCF ------------------------------------------------------------------------------

@needs_shared(HUMANOID_MJCF)
def test_counts_match_reference(usd_model, mjcf_model):
    _, model, idx = usd_model
    _, ref, _, _ = mjcf_model
    assert model.body_count == ref.body_count == 15
    assert model.joint_dof_count == ref.joint_dof_count == 34 == HUMANOID.joint_dof_count + 6
    assert len(idx.target_qd) == 28
    assert sorted(idx.body.tolist()) == list(range(15))
    assert [_name(model.body_label[b]) for b in idx.body] == HUMANOID.body_names


@needs_shared(HUMANOID_MJCF)
def test_mass_and_inertia_match_reference(usd_model, mjcf_model):
    _, model, idx = usd_model
    _, ref, body, _ = mjcf_model
    mass, ref_mass = model.body_mass.numpy(), ref.body_mass.numpy()
    assert abs(mass.sum() - ref_mass.sum()) < 0.01 * ref_mass.sum()
    # tighter, per body: what the asset authors is what Newton computes from the MJCF's geoms (float32 storage)
    np.testing.assert_allclose(mass[idx.body], ref_mass[body], rtol=1e-5)
    np.testing.assert_allclose(model.body_com.numpy()[idx.body], ref.body_com.numpy()[body], atol=1e-6)
    inertia, ref_inertia = model.body_inertia.numpy()[idx.body], ref.body_inertia.numpy()[body]
    scale = np.abs(ref_inertia).max(axis=(1, 2), keepdims=True)
    np.testing.assert_allclose(inertia / scale, ref_inertia / scale, atol=1e-5)
    np.testing.assert_allclose(mass[idx.body], HUMANOID.body_masses, rtol=1e-6)


@needs_shared(HUMANOID_MJCF)
def test_rest_pose_matches_reference(usd_model, mjcf_model):
    _, model, idx = usd_model
    _, ref, body, _ = mjcf_model
    pos = model.body_q.numpy()[idx.body, :3]
    np.testing.assert_allclose(pos, ref.body_q.numpy()[body, :3], atol=1e-3)
    np.testing.assert_allclose(pos, HUMANOID.rest_positions, atol=1e-6)


@needs_shared(HUMANOID_MJCF)
def test_joint_limits_match_reference(usd_model, mjcf_model):
    _, model, idx = usd_model
    _, ref, _, ref_qd = mjcf_model
    for field in ("joint_limit_lower", "joint_limit_upper"):
        np.testing.assert_allclose(getattr(model, field).numpy()[idx.target_qd], getattr(ref, field).numpy()[ref_qd],
                                   atol=1e-6, err_msg=field)
    np.testing.assert_allclose(model.joint_axis.numpy()[idx.target_qd], ref.joint_axis.numpy()[ref_qd])
    # the reference's armature and torque limits too (it has no PD gains: its stiffness/damping are passive)
    np.testing.assert_allclose(model.joint_armature.numpy()[idx.target_qd], ref.joint_armature.numpy()[ref_qd],
                               rtol=1e-6)
    np.testing.assert_allclose(model.joint_effort_limit.numpy()[idx.target_qd],
                               ref.joint_effort_limit.numpy()[ref_qd], rtol=1e-6)


@needs_shared(HUMANOID_MJCF)
def test_contact_friction_matches_reference(usd_model, mjcf_model):
    _, model, _ = usd_model
    _, ref, _, _ = mjcf_model
    for field in ("shape_material_mu", "shape_material_mu_torsional", "shape_material_mu_rolling"):
        got, want = getattr(model, field).numpy(), getattr(ref, field).numpy()
        assert len(got) == len(want) == len(HUMANOID.shapes)
        np.testing.assert_allclose(got, want[0], rtol=1e-6, err_msg=field)
        np.testing.assert_allclose(want, want[0], err_msg=field)


# --- what reaches the Newton model equals HUMANOID's figures (radians, SI) ----------------------------------

def test_gains_limits_armature_reach_the_model(usd_model):
    _, model, idx = usd_model
    d = idx.target_qd
    np.testing.assert_allclose(model.joint_target_ke.numpy()[d], _per_dof("stiffness"), rtol=1e-6)
    np.testing.assert_allclose(model.joint_target_kd.numpy()[d], _per_dof("damping"), rtol=1e-6)
    np.testing.assert_allclose(model.joint_effort_limit.numpy()[d], _per_dof("effort"), rtol=1e-6)
    np.testing.assert_allclose(model.joint_armature.numpy()[d], _per_dof("armature"), rtol=1e-6)
    np.testing.assert_allclose(model.joint_limit_lower.numpy()[d], _per_dof("lower"), atol=1e-6)
    np.testing.assert_allclose(model.joint_limit_upper.numpy()[d], _per_dof("upper"), atol=1e-6)
    mode = model.joint_target_mode.numpy()
    assert np.all(mode[d] == int(newton.JointTargetMode.POSITION))
    assert mode.size == model.joint_dof_count and np.count_nonzero(mode) == d.size  # the root is not driven


def test_index_map_fits_the_tree(usd_model):
    builder, model, idx = usd_model
    types = model.joint_type.numpy()
    for i, b in enumerate(HUMANOID.bodies):
        j = idx.joint[i]
        assert model.joint_child.numpy()[j] == idx.body[i]
        assert model.joint_parent.numpy()[j] == (-1 if b.parent < 0 else idx.body[b.parent])
        assert idx.joint_q_start[i] == model.joint_q_start.numpy()[j]
        assert idx.joint_qd_start[i] == model.joint_qd_start.numpy()[j]
        want = {SPHERICAL: newton.JointType.D6, REVOLUTE: newton.JointType.REVOLUTE, FIXED: newton.JointType.FIXED}
        assert types[j] == (newton.JointType.FREE if b.parent < 0 else want[b.joint.kind])
        shape_body = model.shape_body.numpy()
        assert [builder.shape_label[s] for s in idx.shapes[i]] == [f"{body_path(b.name)}/{s.name}" for s in b.shapes]
        assert all(shape_body[s] == idx.body[i] for s in idx.shapes[i])
    assert sum(len(s) for s in idx.shapes) == model.shape_count


def test_two_characters_get_separate_indices():
    builder = newton.ModelBuilder()
    a = add_character(builder, ASSET)
    b = add_character(builder, ASSET, xform=wp.transform((1.0, 0.0, 0.0), wp.quat_identity()))
    assert set(a.body.tolist()).isdisjoint(b.body.tolist())
    assert np.all(b.body - a.body == NB) and np.all(b.target_qd - a.target_qd == 34)
    q = np.array(builder.body_q)
    np.testing.assert_allclose(q[b.body, :3] - q[a.body, :3], np.tile([1.0, 0.0, 0.0], (NB, 1)), atol=1e-6)


def test_add_character_refuses_a_foreign_asset(tmp_path):
    stage = build_stage()
    stage.RemovePrim(body_path("head"))
    stage.RemovePrim(joint_path("neck"))
    bad = tmp_path / "no_head.usda"
    stage.GetRootLayer().Export(str(bad))
    with pytest.raises(InputError, match="no rigid body /Humanoid/Bodies/head") as err:
        add_character(newton.ModelBuilder(), bad)
    assert str(bad) in str(err.value)


@pytest.mark.parametrize("case", ["missing", "malformed"])
def test_add_character_refuses_an_unloadable_asset(tmp_path, case):
    bad = tmp_path / "broken.usda"
    if case == "malformed":
        bad.write_text("#usda 1.0\n(\n  this is not usd\n")
    with pytest.raises(InputError, match="not found" if case == "missing" else "Newton cannot load") as err:
        add_character(newton.ModelBuilder(), bad)
    assert str(bad) in str(err.value) and "\n" not in str(err.value)


# --- FK: Newton's D6 (X, Y, Z) composes as quat.from_euler(a, "xyz") ----------------------------------------

def test_fk_matches_our_kinematics(usd_model):
    _, model, idx = usd_model
    rng = np.random.default_rng(123)
    poses = 4
    root_pos = rng.uniform(-1.0, 1.0, (poses, 3))
    root_rot = quat.normalize(rng.normal(size=(poses, 4)))
    joint_rot = quat.identity((poses, NB))
    joint_q = np.tile(model.joint_q.numpy(), (poses, 1)).astype(np.float64)
    for i in HUMANOID.actuated_joints:
        j = HUMANOID.bodies[i].joint
        a = rng.uniform(-1.5, 1.5, (poses, j.dof_count))  # beyond the limits too: FK does not care
        joint_q[:, idx.joint_q_start[i]:idx.joint_q_start[i] + j.dof_count] = a
        joint_rot[:, i] = quat.from_euler(a, "xyz") if j.kind == SPHERICAL else quat.from_axis_angle(j.axis, a[:, 0])
    q0 = idx.joint_q_start[0]
    joint_q[:, q0:q0 + 3], joint_q[:, q0 + 3:q0 + 7] = root_pos, root_rot

    want_pos, want_rot = body_transforms(CharacterMotion("a", root_pos, root_rot, joint_rot), "cpu")
    state = model.state()
    for t in range(poses):
        newton.eval_fk(model, wp.array(joint_q[t].astype(np.float32), device="cpu"), model.joint_qd, state)
        body_q = state.body_q.numpy()[idx.body].astype(np.float64)
        np.testing.assert_allclose(body_q[:, :3], want_pos[t], atol=2e-5)
        dots = np.abs(np.sum(quat.normalize(body_q[:, 3:]) * want_rot[t], axis=-1))
        np.testing.assert_allclose(dots, 1.0, atol=1e-5)


# --- it simulates -----------------------------------------------------------------------------------------------

def test_standing_height_from_shapes():
    # the feet's boxes are the lowest shapes: foot origin 0.831416 m below the pelvis, box bottom 0.05 m below it
    assert standing_root_height() == pytest.approx(0.831416 + 0.0225 + 0.0275, abs=1e-9)


def _check_mujoco_sees_limited_hinges(mj, model) -> None:
    """Why D6: SolverMuJoCo gets 28 limited hinges with the asset's ranges, torque limits, armature and PD gains."""
    hinge = 3  # mjJNT_HINGE
    assert mj.njnt == 29 and mj.jnt_type[0] == 0 and np.all(mj.jnt_type[1:] == hinge)
    assert np.all(mj.jnt_limited[1:])
    dof = mj.jnt_dofadr[1:]  # one world: MuJoCo's DOFs are Newton's
    lower, upper = model.joint_limit_lower.numpy(), model.joint_limit_upper.numpy()
    np.testing.assert_allclose(mj.jnt_range[1:], np.stack([lower[dof], upper[dof]], -1), atol=1e-6)
    np.testing.assert_allclose(mj.jnt_actfrcrange[1:, 1], model.joint_effort_limit.numpy()[dof], rtol=1e-6)
    np.testing.assert_allclose(mj.dof_armature, model.joint_armature.numpy(), rtol=1e-6)
    assert mj.nu == 28
    act_dof = mj.jnt_dofadr[mj.actuator_trnid[:, 0]]
    np.testing.assert_allclose(mj.actuator_gainprm[:, 0], model.joint_target_ke.numpy()[act_dof], rtol=1e-6)
    np.testing.assert_allclose(-mj.actuator_biasprm[:, 2], model.joint_target_kd.numpy()[act_dof], rtol=1e-6)


def test_holds_rest_pose_under_mujoco():
    height = standing_root_height()
    builder = newton.ModelBuilder()
    builder.add_ground_plane()
    idx = add_character(builder, ASSET, xform=wp.transform((0.0, 0.0, height + 0.002), wp.quat_identity()))
    model = builder.finalize(device="cpu")
    solver = newton.solvers.SolverMuJoCo(model, use_mujoco_cpu=True)
    _check_mujoco_sees_limited_hinges(solver.mj_model, model)
    state0, state1, control = model.state(), model.state(), model.control()
    control.joint_target_q.assign(model.joint_q)  # PD targets: the rest pose
    dt, steps = 1.0 / 600.0, 300  # 0.5 s
    heights = []
    for _ in range(steps):
        state0.clear_forces()
        solver.step(state0, state1, control, None, dt)
        state0, state1 = state1, state0
        heights.append(state0.body_q.numpy()[idx.root_body, 2])
    body_q = state0.body_q.numpy()
    assert np.isfinite(body_q).all() and np.isfinite(state0.body_qd.numpy()).all()
    assert min(heights) > 0.5
    assert abs(heights[-1] - height) < 0.02  # stood on its feet, did not sink or hop
    feet = body_q[idx.body[[HUMANOID.body_index(f) for f in HUMANOID.foot_bodies]], 2]
    np.testing.assert_allclose(feet, 0.05, atol=0.01)  # foot origins 5 cm above the soles


# --- the USD side -----------------------------------------------------------------------------------------------

def _validation_errors(stage: Usd.Stage) -> list:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 20
    return list(UsdValidation.ValidationContext(validators).Validate(stage))


def test_asset_passes_usd_validation():
    errors = _validation_errors(Usd.Stage.Open(str(ASSET)))
    assert not errors, [f"{e.GetName()}: {e.GetMessage()}" for e in errors]
    # the validators do catch things: a bare stage fails on its metadata
    assert _validation_errors(Usd.Stage.CreateInMemory())


def test_committed_asset_is_what_the_script_writes(tmp_path):
    out = tmp_path / "humanoid.usda"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "build_character.py"), "-o", str(out)], check=True,
                   capture_output=True)
    assert out.read_text() == ASSET.read_text(), "assets/usd/humanoid.usda is stale: run scripts/build_character.py"
    assert export_text() == ASSET.read_text()


def test_stage_metadata_and_skeleton():
    stage = Usd.Stage.Open(str(ASSET))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetMetadata("kilogramsPerUnit") == 1.0
    root = stage.GetDefaultPrim()
    assert root.GetPath() == "/Humanoid" and root.IsA(UsdSkel.Root)
    assert "DeepMimic" in stage.GetRootLayer().documentation
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(SKELETON_PATH))
    assert skel and list(skel.GetJointsAttr().Get()) == HUMANOID.joint_paths
    rest = np.array([np.array(m) for m in skel.GetRestTransformsAttr().Get()])
    bind = np.array([np.array(m) for m in skel.GetBindTransformsAttr().Get()])
    np.testing.assert_allclose(rest[:, 3, :3], HUMANOID.offsets, atol=1e-9)
    np.testing.assert_allclose(bind[:, 3, :3], HUMANOID.rest_positions, atol=1e-9)
    np.testing.assert_allclose(rest[:, :3, :3], np.broadcast_to(np.eye(3), (NB, 3, 3)))
    # UsdSkel's own query agrees: rest transforms composed down the tree are the bind (world) transforms
    query = UsdSkel.Cache().GetSkelQuery(skel)
    assert query.GetTopology().Validate()[0]
    world = query.ComputeJointSkelTransforms(Usd.TimeCode.Default(), atRest=True)
    np.testing.assert_allclose([np.array(m)[3, :3] for m in world], HUMANOID.rest_positions, atol=1e-9)


def test_mass_properties_are_consistent():
    stage = Usd.Stage.Open(str(ASSET))
    for body in HUMANOID.bodies:
        mp = body_mass_properties(body)
        r = quat.to_matrix(mp.principal_axes)
        np.testing.assert_allclose(r @ np.diag(mp.diagonal) @ r.T, mp.inertia, atol=1e-12)
        assert np.all(mp.diagonal > 0)
        assert quat.angle(mp.principal_axes) < math.radians(10)  # the rotation closest to the body axes
        prim = stage.GetPrimAtPath(body_path(body.name))
        assert mp.mass == pytest.approx(HUMANOID.body_masses[HUMANOID.body_index(body.name)], rel=1e-12)
        assert prim.GetAttribute("physics:mass").Get() == pytest.approx(mp.mass, rel=1e-6)
        axes = prim.GetAttribute("physics:principalAxes").Get()  # Gf.Quatf: w first
        got = np.array([*axes.GetImaginary(), axes.GetReal()])
        assert abs(np.dot(got, mp.principal_axes)) == pytest.approx(1.0, abs=1e-6)
        np.testing.assert_allclose(prim.GetAttribute("physics:diagonalInertia").Get(), mp.diagonal, rtol=1e-6)

