"""Whether this machine's Warp kernel cache already holds warpclean's kernels: on a fresh machine the first cleanup
compiles Warp's and mujoco-warp's kernels (minutes on a GPU machine), and the user is told so before it starts."""

from __future__ import annotations

import os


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
