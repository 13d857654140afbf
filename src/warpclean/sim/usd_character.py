"""Author the character asset (`assets/usd/humanoid.usda`) from `warpclean.character.HUMANOID` with pxr's schema API.

Layout (prim paths are a contract: clip stages reference `/Humanoid` and bind animation to `/Humanoid/Skeleton`):

    /Humanoid                  SkelRoot + PhysicsArticulationRootAPI (Newton's add_usd finds the articulation here)
      Skeleton                 UsdSkel.Skeleton: joints = HUMANOID.joint_paths, rest = T-pose
      Bodies/<body>            Xform at the world rest pose, RigidBodyAPI, MassAPI (explicit mass, CoM, inertia)
        <shape>                Sphere / Capsule / Cube with CollisionAPI, purpose "guide"
      Joints/<joint>           D6 (3-DOF), revolute (elbows, knees), fixed (wrists); the root joint is Newton's free one
      Materials/body           physics material (the reference MJCF's friction 1, torsional and rolling 0.05)

Z up, metres, kilograms; the rest pose has the pelvis origin at the world origin (as in the reference MJCF): place
the character with the `xform` of `ModelBuilder.add_usd`.

**3-DOF joints are D6 joints** (`UsdPhysics.Joint` with locked translations and rotX/rotY/rotZ limits and drives),
not `PhysicsSphericalJoint`. Newton 1.8's `add_usd` turns a spherical joint into a BALL joint and drops its cone
limits and drive gains, and SolverMuJoCo never limits BALL joints. A D6 joint with three angular axes reaches
SolverMuJoCo as three limited hinges X, Y, Z carrying the asset's gains: exactly the reference MJCF, which is how
DeepMimic's humanoid was tuned. The cost: PD targets are per-axis angles (intrinsic Euler X, Y, Z, i.e.
`quat.from_euler(a, "xyz")`), ill-conditioned where the middle (Y) angle nears ±90°.

Units at the boundary: UsdPhysics angles are degrees, so limits are written in degrees and drive stiffness/damping
per degree (N·m/deg, N·m·s/deg); Newton converts them back to radians. maxForce is the torque limit in N·m. The
armature (kg·m², not angular, so unconverted) goes in `newton:armature` of NewtonJointAPI (newton-usd-schemas),
which add_usd reads.

Mass: Newton's importer gives shapes density 1000 unless told otherwise, but a body whose MassAPI authors mass,
centerOfMass, diagonalInertia and principalAxes takes exactly those. We compute them from the shapes' densities
(solid spheres, capsules as cylinder + two hemispheres, boxes), move each shape's inertia to the body's centre of
mass (parallel-axis theorem) and diagonalise; each shape also carries its density in a shape-level MassAPI so that
a consumer aggregating shapes gets the same body mass.

Colliders are `guide` purpose: the bodies sit at the rest pose while animation lives on the Skeleton, so a DCC
shows the animated armature, not static T-pose capsules (pass `force_show_colliders=True` to Newton to draw them).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade, UsdSkel, Vt

from .. import quat
from ..atomic import atomic_path
from ..character import FIXED, FREE, HUMANOID, REVOLUTE, SPHERICAL, Body, Character, Shape

try:  # registers NewtonJointAPI / NewtonMaterialAPI so the stage's applied schemas resolve
    import newton_usd_schemas  # noqa: F401
except ImportError:  # pragma: no cover - authored by name either way
    pass

ROOT_PATH = "/Humanoid"
SKELETON_PATH = f"{ROOT_PATH}/Skeleton"
BODIES_PATH = f"{ROOT_PATH}/Bodies"
JOINTS_PATH = f"{ROOT_PATH}/Joints"
MATERIAL_PATH = f"{ROOT_PATH}/Materials/body"

FRICTION = 1.0  # the reference MJCF's geom friction "1.0 0.05 0.05"
TORSIONAL_FRICTION = 0.05
ROLLING_FRICTION = 0.05

CREDIT = ("Proportions, densities, joint ranges, PD gains, armature and torque limits are those of the DeepMimic "
          "humanoid as shipped by MimicKit in humanoid.xml (Apache-2.0, (c) the MimicKit/DeepMimic authors). "
          "Authored by warpclean's scripts/build_character.py from warpclean.character.HUMANOID.")

_AXIS_TOKEN = {0: UsdGeom.Tokens.x, 1: UsdGeom.Tokens.y, 2: UsdGeom.Tokens.z}
_DIGITS = 10  # significant digits kept before float32 attributes: the text does not depend on LAPACK noise


def body_path(name: str) -> str:
    return f"{BODIES_PATH}/{name}"


def joint_path(name: str) -> str:
    return f"{JOINTS_PATH}/{name}"


@dataclass(frozen=True)
class MassProperties:
    """A rigid body's mass properties in its own frame.

    mass: kg. com: [3] centre of mass, m. inertia: [3, 3] about the centre of mass, kg·m². diagonal: [3] principal
    moments and principal_axes: x y z w quaternion R with inertia = R diag(diagonal) Rᵀ.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    diagonal: np.ndarray
    principal_axes: np.ndarray


def shape_mass_properties(shape: Shape) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, centre [3] m, inertia [3, 3] about that centre in the body frame kg·m²) of one solid shape."""
    m, rho, r = shape.mass, shape.density, shape.radius
    if shape.kind == "sphere":
        return m, np.asarray(shape.p0, float), np.eye(3) * (0.4 * m * r * r)
    if shape.kind == "box":
        e2 = (2.0 * np.asarray(shape.half_extents, float)) ** 2
        return m, np.asarray(shape.p0, float), np.diag([e2[1] + e2[2], e2[0] + e2[2], e2[0] + e2[1]]) * (m / 12.0)
    if shape.kind == "capsule":
        p0, p1 = np.asarray(shape.p0, float), np.asarray(shape.p1, float)
        d = p1 - p0
        h = float(np.linalg.norm(d))
        m_cyl = rho * math.pi * r * r * h
        m_hemi = rho * 2.0 / 3.0 * math.pi * r**3
        i_axis = m_cyl * r * r / 2.0 + 2.0 * m_hemi * 0.4 * r * r
        # each hemisphere about its own centroid (3r/8 from its flat face) is (83/320) m r², moved h/2 + 3r/8 away
        i_perp = m_cyl * (h * h / 12.0 + r * r / 4.0) + 2.0 * m_hemi * (0.4 * r * r + h * h / 4.0 + 3.0 * h * r / 8.0)
        u = d / h if h > 0 else np.array([0.0, 0.0, 1.0])
        inertia = i_perp * np.eye(3) + (i_axis - i_perp) * np.outer(u, u)
        return m, 0.5 * (p0 + p1), inertia
    raise ValueError(f"unknown shape kind {shape.kind!r}")


def _principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments and the rotation (x y z w) closest to identity that diagonalises `inertia`."""
    off = inertia - np.diag(np.diag(inertia))
    if np.abs(off).max() <= 1e-12 * max(np.abs(inertia).max(), 1e-30):
        return np.diag(inertia).copy(), quat.identity()
    w, v = np.linalg.eigh(inertia)
    # Assign each eigenvector to the body axis it is closest to and make it point that way, so the rotation is
    # the small one (and the same on every machine).
    cols = np.zeros(3, dtype=int)
    free = [0, 1, 2]
    for axis in range(3):
        k = max(free, key=lambda j: abs(v[axis, j]))
        cols[axis] = k
        free.remove(k)
    r = v[:, cols]
    r *= np.sign(np.diag(r))
    if np.linalg.det(r) < 0:
        r[:, 2] *= -1.0
    return w[cols], quat.from_matrix(r)


def body_mass_properties(body: Body) -> MassProperties:
    """Combine a body's shapes: total mass, centre of mass, inertia about it (parallel axis), principal axes."""
    parts = [shape_mass_properties(s) for s in body.shapes]
    mass = sum(p[0] for p in parts)
    com = sum(p[0] * p[1] for p in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in parts:
        d = c - com
        inertia += i + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    diagonal, axes = _principal_axes(inertia)
    return MassProperties(float(mass), com, inertia, diagonal, axes)


def _sig(v: float) -> float:
    return float(f"{float(v):.{_DIGITS}g}") + 0.0  # + 0.0: no "-0" in the text


def _r(x) -> list[float]:
    return [_sig(v) for v in np.ravel(x)]


def _vec3f(x) -> Gf.Vec3f:
    return Gf.Vec3f(*_r(x))


def _quatf(q_xyzw) -> Gf.Quatf:
    x, y, z, w = _r(q_xyzw)
    return Gf.Quatf(w, x, y, z)  # USD is w x y z


def _translation(t) -> Gf.Matrix4d:
    return Gf.Matrix4d().SetTranslate(Gf.Vec3d(*_r(t)))


def _rot_z_to(u: np.ndarray) -> np.ndarray:
    """Shortest rotation (x y z w) taking +Z onto the unit vector u."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, u))
    if c < -1.0 + 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    q = np.array([*np.cross(z, u), 1.0 + c])
    return q / np.linalg.norm(q)


def _author_shape(stage: Usd.Stage, parent: str, shape: Shape, material: UsdShade.Material) -> None:
    path = f"{parent}/{shape.name}"
    if shape.kind == "sphere":
        gprim = UsdGeom.Sphere.Define(stage, path)
        gprim.CreateRadiusAttr(_sig(shape.radius))
        gprim.AddTranslateOp().Set(Gf.Vec3d(*_r(shape.p0)))
    elif shape.kind == "capsule":
        p0, p1 = np.asarray(shape.p0, float), np.asarray(shape.p1, float)
        d = p1 - p0
        length = float(np.linalg.norm(d))
        u = d / length
        gprim = UsdGeom.Capsule.Define(stage, path)
        gprim.CreateRadiusAttr(_sig(shape.radius))
        gprim.CreateHeightAttr(_sig(length))  # the cylinder part, caps excluded
        gprim.AddTranslateOp().Set(Gf.Vec3d(*_r(0.5 * (p0 + p1))))
        aligned = np.flatnonzero(np.abs(np.abs(u) - 1.0) < 1e-12)
        if aligned.size:  # along a body axis: say so with `axis` (flipping ends changes nothing)
            gprim.CreateAxisAttr(_AXIS_TOKEN[int(aligned[0])])
        else:
            gprim.CreateAxisAttr(UsdGeom.Tokens.z)
            gprim.AddOrientOp().Set(_quatf(_rot_z_to(u)))
    elif shape.kind == "box":
        gprim = UsdGeom.Cube.Define(stage, path)
        gprim.CreateSizeAttr(1.0)
        gprim.AddTranslateOp().Set(Gf.Vec3d(*_r(shape.p0)))
        gprim.AddScaleOp().Set(Gf.Vec3f(*_r(2.0 * np.asarray(shape.half_extents))))
    else:
        raise ValueError(f"unknown shape kind {shape.kind!r}")
    UsdGeom.Imageable(gprim).CreatePurposeAttr(UsdGeom.Tokens.guide)
    _set_extent(gprim)
    UsdPhysics.CollisionAPI.Apply(gprim.GetPrim())
    UsdPhysics.MassAPI.Apply(gprim.GetPrim()).CreateDensityAttr(float(shape.density))
    UsdShade.MaterialBindingAPI.Apply(gprim.GetPrim()).Bind(
        material, UsdShade.Tokens.weakerThanDescendants, "physics")


def _set_extent(gprim) -> None:
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(UsdGeom.Boundable(gprim), Usd.TimeCode.Default())
    if extent:
        gprim.CreateExtentAttr(extent)


def _author_material(stage: Usd.Stage) -> UsdShade.Material:
    UsdGeom.Scope.Define(stage, MATERIAL_PATH.rsplit("/", 1)[0])
    material = UsdShade.Material.Define(stage, MATERIAL_PATH)
    api = UsdPhysics.MaterialAPI.Apply(material.GetPrim())
    api.CreateStaticFrictionAttr(FRICTION)
    api.CreateDynamicFrictionAttr(FRICTION)
    api.CreateRestitutionAttr(0.0)
    prim = material.GetPrim()
    prim.AddAppliedSchema("NewtonMaterialAPI")
    prim.CreateAttribute("newton:torsionalFriction", Sdf.ValueTypeNames.Float, False).Set(TORSIONAL_FRICTION)
    prim.CreateAttribute("newton:rollingFriction", Sdf.ValueTypeNames.Float, False).Set(ROLLING_FRICTION)
    return material


def _author_body(stage: Usd.Stage, body: Body, rest_pos: np.ndarray, material: UsdShade.Material) -> None:
    path = body_path(body.name)
    xf = UsdGeom.Xform.Define(stage, path)
    xf.AddTranslateOp().Set(Gf.Vec3d(*_r(rest_pos)))
    prim = xf.GetPrim()
    UsdPhysics.RigidBodyAPI.Apply(prim)
    mp = body_mass_properties(body)
    mass_api = UsdPhysics.MassAPI.Apply(prim)
    mass_api.CreateMassAttr(_sig(mp.mass))
    mass_api.CreateCenterOfMassAttr(_vec3f(mp.com))
    mass_api.CreateDiagonalInertiaAttr(_vec3f(mp.diagonal))
    mass_api.CreatePrincipalAxesAttr(_quatf(mp.principal_axes))
    for shape in body.shapes:
        _author_shape(stage, path, shape, material)


def _deg(x: float) -> float:
    return _sig(math.degrees(x))


def _per_deg(k: float) -> float:
    """A gain per radian -> per degree (UsdPhysics drive units)."""
    return _sig(k * math.pi / 180.0)


def _set_armature(prim: Usd.Prim, armature: float) -> None:
    prim.AddAppliedSchema("NewtonJointAPI")
    prim.CreateAttribute("newton:armature", Sdf.ValueTypeNames.Float, False).Set(float(armature))


def _author_joint(stage: Usd.Stage, character: Character, body: Body) -> None:
    j = body.joint
    path = joint_path(j.name)
    parent = character.bodies[body.parent]
    if j.kind == SPHERICAL:
        joint = UsdPhysics.Joint.Define(stage, path)
    elif j.kind == REVOLUTE:
        joint = UsdPhysics.RevoluteJoint.Define(stage, path)
    elif j.kind == FIXED:
        joint = UsdPhysics.FixedJoint.Define(stage, path)
    else:
        raise ValueError(f"joint {j.name}: kind {j.kind!r} has no USD joint (the free root is Newton's)")
    joint.CreateBody0Rel().SetTargets([Sdf.Path(body_path(parent.name))])
    joint.CreateBody1Rel().SetTargets([Sdf.Path(body_path(body.name))])
    # body frames are pure translations of each other in the rest pose: the joint sits at the child's origin
    joint.CreateLocalPos0Attr(_vec3f(body.offset))
    joint.CreateLocalRot0Attr(Gf.Quatf(1.0))
    joint.CreateLocalPos1Attr(Gf.Vec3f(0.0))
    joint.CreateLocalRot1Attr(Gf.Quatf(1.0))
    prim = joint.GetPrim()
    if j.kind == SPHERICAL:
        for dof in ("transX", "transY", "transZ"):  # low > high locks the axis
            lim = UsdPhysics.LimitAPI.Apply(prim, dof)
            lim.CreateLowAttr(1.0)
            lim.CreateHighAttr(-1.0)
        for k, dof in enumerate(("rotX", "rotY", "rotZ")):  # Newton keeps this order: the DOFs compose X, Y, Z
            lim = UsdPhysics.LimitAPI.Apply(prim, dof)
            lim.CreateLowAttr(_deg(j.lower[k]))
            lim.CreateHighAttr(_deg(j.upper[k]))
            _author_drive(prim, dof, j)
    elif j.kind == REVOLUTE:
        axis = np.flatnonzero(np.abs(np.asarray(j.axis)) > 0.5)
        if axis.size != 1 or np.asarray(j.axis)[axis[0]] < 0:
            raise ValueError(f"joint {j.name}: axis {j.axis} is not +X, +Y or +Z")
        joint.CreateAxisAttr(_AXIS_TOKEN[int(axis[0])])
        joint.CreateLowerLimitAttr(_deg(j.lower[0]))
        joint.CreateUpperLimitAttr(_deg(j.upper[0]))
        _author_drive(prim, UsdPhysics.Tokens.angular, j)
    if j.kind in (SPHERICAL, REVOLUTE):
        _set_armature(prim, j.armature)


def _author_drive(prim: Usd.Prim, dof: str, j) -> None:
    drive = UsdPhysics.DriveAPI.Apply(prim, dof)
    drive.CreateTypeAttr(UsdPhysics.Tokens.force)
    drive.CreateStiffnessAttr(_per_deg(j.stiffness))
    drive.CreateDampingAttr(_per_deg(j.damping))
    drive.CreateMaxForceAttr(float(j.effort))
    drive.CreateTargetPositionAttr(0.0)


def _author_skeleton(stage: Usd.Stage, character: Character) -> None:
    skel = UsdSkel.Skeleton.Define(stage, SKELETON_PATH)
    skel.CreateJointsAttr(Vt.TokenArray(character.joint_paths))
    skel.CreateJointNamesAttr(Vt.TokenArray(character.body_names))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_translation(b.offset) for b in character.bodies]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_translation(p) for p in character.rest_positions]))


def build_stage(character: Character = HUMANOID) -> Usd.Stage:
    """The character asset as an in-memory stage."""
    if character.bodies[0].joint.kind != FREE:
        raise ValueError("the first body must be the free root")
    stage = Usd.Stage.CreateInMemory("humanoid.usda")
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    layer = stage.GetRootLayer()
    layer.documentation = f"warpclean character asset '{character.name}'. {CREDIT}"
    layer.customLayerData = {
        "warpclean": {"asset": "character", "character": character.name, "format_version": 1},
        "credits": {"source": "DeepMimic humanoid, MimicKit humanoid.xml", "license": "Apache-2.0"},
    }

    root = UsdSkel.Root.Define(stage, ROOT_PATH)
    stage.SetDefaultPrim(root.GetPrim())
    UsdPhysics.ArticulationRootAPI.Apply(root.GetPrim())
    _author_skeleton(stage, character)
    material = _author_material(stage)
    UsdGeom.Scope.Define(stage, BODIES_PATH)
    for body, pos in zip(character.bodies, character.rest_positions):
        _author_body(stage, body, pos, material)
    UsdGeom.Scope.Define(stage, JOINTS_PATH)
    for body in character.bodies[1:]:
        _author_joint(stage, character, body)
    return stage


def export_text(character: Character = HUMANOID) -> str:
    """The asset's .usda text (what `write_character` writes)."""
    stage = build_stage(character)  # keep the stage alive while its layer is read
    return stage.GetRootLayer().ExportToString()


def write_character(path: str | os.PathLike, character: Character = HUMANOID) -> Path:
    """Write the asset to `path` (.usda), atomically. Returns the path."""
    path = Path(path)
    text = export_text(character)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600; the asset is meant to be shared
    return path
