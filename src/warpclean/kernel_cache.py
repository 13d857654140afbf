"""Whether this machine's Warp kernel cache already holds warpclean's kernels: on a fresh machine the first cleanup
compiles Warp's and mujoco-warp's kernels (minutes on a GPU machine), and the user is told so before it starts."""

from __future__ import annotations

import importlib
import os
import pkgutil


def kernels_cached(device: str) -> bool | None:
    """True when the kernel cache holds our tracking kernels compiled for `device` ("cpu" or "cuda:N"), False when
    it does not, None when this Warp cannot say (its cache layout is not the one read here)."""
    try:
        import warp as wp

        import warpclean.kernels.tracking as tracking

        wp.init()  # the cache directory is known once Warp is initialised
        module = wp.get_module(tracking.__name__)
        block_dim = 1 if str(device).startswith("cpu") else 256  # Warp's default per device kind
        ident = module.get_module_identifier(block_dim)
        return os.path.isdir(os.path.join(wp.config.kernel_cache_dir, ident))
    except Exception:  # a Warp without these internals: no notice rather than a wrong one
        return None


def first_run_notice(device: str) -> str | None:
    """The line to print before a cleanup whose kernels must be compiled first, else None."""
    if kernels_cached(device) is not False:
        return None
    import warp as wp

    return (f"warpclean: first run on this machine for {device}: compiling Warp and mujoco-warp kernels before "
            f"training (minutes on a fresh machine; kept in {wp.config.kernel_cache_dir} for later runs)")


# Modules a cleanup launches, compiled side by side before it starts when the cache is cold (Warp otherwise compiles
# each module serially at its first launch). Only packages of our stack, matched by module-name prefix; kernels made
# at run time (mujoco-warp's and Newton's per-model kernels, module "unique") are not known yet and still compile
# at their first launch.
PRELOAD_PREFIXES = ("warpclean.kernels.", "newton._src.solvers.mujoco.", "newton._src.sim.articulation")
# mujoco-warp's modules, on a CUDA device only (on the CPU the solver runs MuJoCo C), minus those a rigid-body
# cleanup never launches (rendering, rays, flex, SDF collisions, derivatives, inverse dynamics, sleeping)
MUJOCO_WARP_PREFIX = "mujoco_warp._src."
MUJOCO_WARP_UNUSED = ("bvh", "collision_flex", "collision_sdf", "derivative", "inverse", "ray", "render",
                      "render_util", "sleep")


def modules_to_preload(device: str, registered: list[str]) -> list[str]:
    """The names among `registered` (Warp's module registry) that a cleanup on `device` launches."""
    chosen = [name for name in registered if name.startswith(PRELOAD_PREFIXES)]
    if not str(device).startswith("cpu"):
        chosen += [name for name in registered if name.startswith(MUJOCO_WARP_PREFIX)
                   and name[len(MUJOCO_WARP_PREFIX):] not in MUJOCO_WARP_UNUSED]
    return chosen


def preload_kernels(device: str, max_workers: int | None = None) -> list[str]:
    """Compile (or load from the cache) the modules of `modules_to_preload` for `device` in parallel, one thread
    per core by default; returns their names. Compilation runs in native code, so threads overlap; a module that
    fails here is left to fail where it is first launched, with Warp's own error."""
    import warp as wp

    import warpclean.kernels as kernel_package

    for info in pkgutil.iter_modules(kernel_package.__path__):  # registers every kernel module of ours
        importlib.import_module(f"warpclean.kernels.{info.name}")
    if not str(device).startswith("cpu"):
        try:
            importlib.import_module("mujoco_warp")  # registers its modules (Newton imports it at solver build)
        except ImportError:
            pass
    from warp._src.context import user_modules

    names = modules_to_preload(device, list(user_modules))
    workers = max_workers if max_workers is not None else max(1, os.cpu_count() or 1)
    try:
        wp.force_load(device=device, modules=[user_modules[n] for n in names], max_workers=workers)
    except Exception:  # e.g. a module this card cannot build: the launch that needs it reports it
        pass
    return names
