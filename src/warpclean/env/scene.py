"""The Newton scene a clip is cleaned in: N worlds, M characters per world, a ground plane, SolverMuJoCo.

Characters of one world collide with each other and with themselves (non-adjacent bodies, minus the pairs that
overlap in the rest pose); worlds never interact. Every world is a copy of one template, so world w's entities sit
at w * (entities per world) + local index: the index maps below are per world and local.

mujoco-warp simulates Newton's worlds as separate MuJoCo worlds, all at the origin. MuJoCo C (`use_mujoco_cpu`,
about 18x faster than mujoco-warp on Warp's CPU device) simulates only one world, so there the copies share one
Newton world, placed `world_offset[w]` apart (further than the clip reaches) so they never touch; the env's gather
and reset kernels remove and add that offset, and nothing else sees it.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import newton
import numpy as np
import warp as wp

from ..character import HUMANOID, Character
from ..sim.character_model import CharacterIndices, add_character, standing_root_height
from .config import SimCfg


@dataclass
class Scene:
    model: newton.Model
    solver: newton.solvers.SolverMuJoCo
    state_0: newton.State
    state_1: newton.State
    control: newton.Control
    cfg: SimCfg
    num_worlds: int
    num_characters: int
    character: Character
    indices: list[CharacterIndices]  # per character of the template world (local indices)
    bodies_per_world: int
    coords_per_world: int
    dofs_per_world: int
    # device maps, [M, B] / [M, Q] / [M] (local to a world)
    body_map: wp.array
    coord_map: wp.array
    dof_map: wp.array
    root_coord: wp.array
    root_dof: wp.array
    # props: local body index, free-joint coordinate and DOF starts [P] (empty when the clip has none)
    prop_body: wp.array = None
    prop_coord: wp.array = None
    prop_dof: wp.array = None
    num_props: int = 0
    world_offset: wp.array = None  # [N] vec3, where world w's origin sits in the simulation (zero for mujoco-warp)
    graph: object = None

    def clear_solver_buffers(self, worlds) -> None:
        """Zero mujoco-warp's warm start and applied inputs of the flagged env worlds (a torch bool [N]), which a
        world that blew up would carry into its next episode (Newton's `SolverMuJoCo.reset`, joint state left as the
        env's reset wrote it). MuJoCo C, whose worlds share one MjData, resets a diverged simulation itself."""
        if self.solver.use_mujoco_cpu or self.model.world_count != self.num_worlds:
            return
        import torch

        mask = torch.cat([worlds.to(torch.bool), worlds.new_zeros(1, dtype=torch.bool)])  # + Newton's global world
        self.solver.reset(self.state_0, world_mask=wp.from_torch(mask.contiguous(), dtype=wp.bool), flags=0)

    def simulate(self, after_substep: Callable[[], None] | None = None) -> None:
        """Advance one control step (cfg.substeps physics steps), replaying a captured CUDA graph when there is one.

        `after_substep`, when given, is called after every physics step with `state_0` holding its result (the
        playback samples the simulation between control steps that way); the graph is not used then.
        """
        if self.graph is not None and after_substep is None:
            wp.capture_launch(self.graph)
        else:
            self._substeps(after_substep)

    def _substeps(self, after_substep: Callable[[], None] | None = None) -> None:
        for _ in range(self.cfg.substeps):
            self.solver.step(self.state_0, self.state_1, self.control, None, self.cfg.physics_dt)
            self.state_0, self.state_1 = self.state_1, self.state_0
            if after_substep is not None:
                after_substep()

    def capture(self) -> None:
        """Capture the substep loop in a CUDA graph (an even substep count leaves state_0 where it started)."""
        if not self.model.device.is_cuda or not self.cfg.cuda_graph:
            return
        assert self.cfg.substeps % 2 == 0, "graph capture swaps states: use an even number of substeps"
        self._substeps()  # warm-up outside the capture (allocations, lazy kernel loads)
        with wp.ScopedCapture(device=self.model.device) as cap:
            self._substeps()
        self.graph = cap.graph


def rest_overlap_filter_pairs(indices: CharacterIndices) -> list[tuple[int, int]]:
    """Newton shape pairs of one character that overlap in the rest pose: the analysis lists (and skips) them,
    the simulation must not push them apart either."""
    from ..sim.shapes import build_pairs

    ch = indices.character
    pairs = []
    for e in build_pairs([("c", ch)]).excluded:
        if e["reason"] != "rest_overlap":
            continue
        ids = []
        for body, shape in ((e["pair"][1], e["shapes"][0]), (e["pair"][3], e["shapes"][1])):
            b = ch.body_index(body)
            ids.append(indices.shapes[b][[s.name for s in ch.bodies[b].shapes].index(shape)])
        pairs.append((ids[0], ids[1]))
    return pairs


BODY_SOLMIX = 1e-3
"""solmix of the characters' shapes when their contact time constant is set: against the ground's and the props'
1.0, MuJoCo takes 99.9% of such a contact's solref from the other geom, so only body-body contacts change."""


def set_body_contact_timeconst(builder: newton.ModelBuilder, indices: CharacterIndices, timeconst: float) -> None:
    """Give one added character's shapes MuJoCo contact solref (timeconst, 1) through Newton's shape material
    (SolverMuJoCo maps ke = 1/tc^2, kd = 2/tc to exactly that solref) and a tiny solmix (`BODY_SOLMIX`)."""
    if not timeconst > 0.0:
        raise ValueError(f"body_contact_timeconst must be > 0 s, got {timeconst}")
    solmix = builder.custom_attributes["mujoco:geom_solmix"].values
    for shapes in indices.shapes:
        for s in shapes:
            builder.shape_material_ke[s] = 1.0 / timeconst**2
            builder.shape_material_kd[s] = 2.0 / timeconst
            solmix[s] = BODY_SOLMIX


def set_contact_gap(builder: newton.ModelBuilder, gap: float | None) -> None:
    """The contact gap (`SimCfg.contact_gap`) of the shapes added to `builder` from now on; None keeps Newton's."""
    if gap is None:
        return
    if not gap >= 0.0:
        raise ValueError(f"contact_gap must be >= 0 m, got {gap}")
    builder.rigid_gap = gap


def set_body_friction(builder: newton.ModelBuilder, indices: CharacterIndices, mu: float) -> None:
    """One added character's shapes get friction coefficient mu (MuJoCo's geom friction, sliding)."""
    if not mu >= 0.0:
        raise ValueError(f"body_friction must be >= 0, got {mu}")
    for shapes in indices.shapes:
        for s in shapes:
            builder.shape_material_mu[s] = mu


def world_spacing_for(extent_xy: tuple[float, float], margin: float = 4.0) -> tuple[float, float, float]:
    """Offset between neighbouring world copies sharing one simulated world (MuJoCo C): along the axis the clip
    travels least, by its reach plus a margin (a body's reach around its root, and a ball rolling a little)."""
    ex, ey = extent_xy
    return (0.0, ey + margin, 0.0) if ey <= ex else (ex + margin, 0.0, 0.0)


def add_prop_body(builder: newton.ModelBuilder, prop) -> tuple[int, int, int]:
    """A prop (`clip.Prop`) as a free rigid ball of its radius, mass, friction and restitution, at the origin on the
    ground; the characters can only move it by touching it. Returns (body, first coordinate, first dof) of its free
    joint."""
    b = builder.add_body(xform=wp.transform(wp.vec3(0.0, 0.0, prop.radius), wp.quat_identity()),
                         label=f"prop_{prop.name}")
    density = prop.mass / (4.0 / 3.0 * np.pi * prop.radius**3)
    shape_cfg = newton.ModelBuilder.ShapeConfig(density=density, mu=prop.friction, restitution=prop.restitution)
    builder.add_shape_sphere(b, radius=prop.radius, cfg=shape_cfg, label=f"prop_{prop.name}_sphere")
    j = builder.joint_count - 1  # the free joint add_body made
    assert builder.joint_child[j] == b
    return b, builder.joint_q_start[j], builder.joint_qd_start[j]


def build_solver(model: newton.Model, cfg: SimCfg, mujoco_c: bool,
                 per_sim_world: int = 1) -> newton.solvers.SolverMuJoCo:
    """SolverMuJoCo with the settings of `cfg` (MuJoCo C or mujoco-warp), contact and constraint capacity for
    `per_sim_world` world copies in one simulated world."""
    njmax = None if cfg.njmax_per_world is None else cfg.njmax_per_world * per_sim_world
    njmax_nnz = None
    if mujoco_c and njmax is not None:
        # Newton also builds a mujoco-warp copy of the data, which MuJoCo C does not step; its sparse Jacobian's
        # default capacity is counted over every body pair of the one simulated world (the scene build at 32
        # copies: 6.0 s, 4.1 s with this). A row touches the dofs of one copy at most: that is enough.
        njmax_nnz = njmax * max(model.joint_dof_count // per_sim_world, 1)
    solver = newton.solvers.SolverMuJoCo(
        model, use_mujoco_cpu=mujoco_c, solver=cfg.solver, integrator=cfg.integrator, cone=cfg.cone,
        iterations=cfg.iterations, ls_iterations=cfg.ls_iterations, impratio=cfg.impratio,
        nconmax=None if cfg.nconmax_per_world is None else cfg.nconmax_per_world * per_sim_world,
        njmax=njmax, njmax_nnz=njmax_nnz)
    if not cfg.warn_linesearch_limit:
        quiet_linesearch_warning(solver)
    return solver


def quiet_linesearch_warning(solver: newton.solvers.SolverMuJoCo) -> None:
    """Clear mujoco-warp's line-search-limit bit from the overflows it prints (before the first step: its kernels are
    specialised on the mask). MuJoCo C has no such print (no mujoco-warp model)."""
    mjw_model = getattr(solver, "mjw_model", None)
    if mjw_model is None:
        return
    from mujoco_warp import OverflowType

    mjw_model.opt.warn_overflow = int(mjw_model.opt.warn_overflow) & ~int(OverflowType.LS_ITERATIONS)


def build_scene(num_worlds: int, num_characters: int = 1, cfg: SimCfg | None = None, device: str | None = None,
                asset_path: str | os.PathLike | None = None, character: Character = HUMANOID,
                spacing: float = 2.0, props: list | None = None,
                world_spacing: tuple[float, float, float] = (0.0, 20.0, 0.0)) -> Scene:
    """spacing: between the template's characters (they start there; resets move them). world_spacing: between
    world copies when they share one simulated world (MuJoCo C), see `world_spacing_for`."""
    cfg = cfg or SimCfg()
    template = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(template)
    template.default_shape_cfg.mu = cfg.friction
    set_contact_gap(template, cfg.contact_gap)
    indices = []
    height = standing_root_height(character)
    for m in range(num_characters):
        xf = wp.transform(wp.vec3(0.0, spacing * m, height), wp.quat_identity())
        idx = add_character(template, asset_path, xform=xf, character=character, enable_self_collisions=True)
        for a, b in rest_overlap_filter_pairs(idx):
            template.add_shape_collision_filter_pair(a, b)
        if cfg.body_contact_timeconst is not None:
            set_body_contact_timeconst(template, idx, cfg.body_contact_timeconst)
        if cfg.body_friction is not None:
            set_body_friction(template, idx, cfg.body_friction)
        indices.append(idx)
    prop_body, prop_coord, prop_dof = [], [], []
    for p in props or []:
        b, c, d = add_prop_body(template, p)
        prop_body.append(b)
        prop_coord.append(c)
        prop_dof.append(d)

    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    mujoco_c = cfg.mujoco_cpu_on(device)
    one_world = mujoco_c and num_worlds > 1
    offsets = np.zeros((num_worlds, 3))
    if one_world:  # MuJoCo C: copies in one world, apart
        offsets = np.arange(num_worlds)[:, None] * np.asarray(world_spacing, np.float64)[None]
        builder.begin_world()
        builder.replicate(template, num_worlds, separate_worlds=False,
                          xforms=[wp.transform(wp.vec3(*o), wp.quat_identity()) for o in offsets])
        builder.end_world()
    else:
        builder.replicate(template, num_worlds)
    builder.default_shape_cfg.mu = cfg.friction
    set_contact_gap(builder, cfg.contact_gap)
    builder.add_ground_plane()
    model = builder.finalize(device=device)

    per_sim_world = num_worlds if one_world else 1  # contact and constraint capacity of one simulated world
    solver = build_solver(model, cfg, mujoco_c, per_sim_world)

    q = len(indices[0].target_q)
    body_map = np.stack([i.body for i in indices]).astype(np.int32)
    coord_map = np.stack([i.target_q for i in indices]).astype(np.int32)
    dof_map = np.stack([i.target_qd for i in indices]).astype(np.int32)
    root_coord = np.array([i.joint_q_start[0] for i in indices], dtype=np.int32)
    root_dof = np.array([i.joint_qd_start[0] for i in indices], dtype=np.int32)
    assert coord_map.shape == (num_characters, q)
    scene = Scene(
        model=model, solver=solver, state_0=model.state(), state_1=model.state(), control=model.control(), cfg=cfg,
        num_worlds=num_worlds, num_characters=num_characters, character=character, indices=indices,
        bodies_per_world=template.body_count, coords_per_world=template.joint_coord_count,
        dofs_per_world=template.joint_dof_count,
        body_map=wp.array(body_map, dtype=wp.int32, device=model.device),
        coord_map=wp.array(coord_map, dtype=wp.int32, device=model.device),
        dof_map=wp.array(dof_map, dtype=wp.int32, device=model.device),
        root_coord=wp.array(root_coord, dtype=wp.int32, device=model.device),
        root_dof=wp.array(root_dof, dtype=wp.int32, device=model.device),
        prop_body=wp.array(np.asarray(prop_body, np.int32), dtype=wp.int32, device=model.device),
        prop_coord=wp.array(np.asarray(prop_coord, np.int32), dtype=wp.int32, device=model.device),
        prop_dof=wp.array(np.asarray(prop_dof, np.int32), dtype=wp.int32, device=model.device),
        num_props=len(prop_body),
        world_offset=wp.array(offsets.astype(np.float32), dtype=wp.vec3, device=model.device),
    )
    assert model.body_count == num_worlds * scene.bodies_per_world
    assert model.joint_coord_count == num_worlds * scene.coords_per_world
    newton.eval_fk(model, model.joint_q, model.joint_qd, scene.state_0)
    return scene
