"""The first-run notice: the kernel cache is read for our tracking kernels on the device in use."""

import pytest
import warp as wp

import warpclean.kernels.tracking as tracking
from warpclean import kernel_cache


def test_kernels_cached_after_the_module_is_loaded():
    wp.load_module(tracking, device="cpu")
    assert kernel_cache.kernels_cached("cpu") is True
    assert kernel_cache.first_run_notice("cpu") is None


def test_notice_when_the_kernels_are_not_cached(monkeypatch, tmp_path):
    monkeypatch.setattr(wp.config, "kernel_cache_dir", str(tmp_path))  # an empty cache: a fresh machine
    assert kernel_cache.kernels_cached("cpu") is False
    notice = kernel_cache.first_run_notice("cpu")
    assert "compiling Warp and mujoco-warp kernels" in notice and str(tmp_path) in notice


def test_modules_to_preload_keeps_the_stack_s_launched_modules():
    registered = ["warpclean.kernels.tracking", "newton._src.solvers.mujoco.kernels", "newton._src.sim.articulation",
                  "newton._src.solvers.xpbd.kernels", "mujoco_warp._src.forward", "mujoco_warp._src.render",
                  "mujoco_warp._src.collision_sdf", "step_kernel_1a2b3c", "some_user_module"]
    on_cpu = kernel_cache.modules_to_preload("cpu", registered)
    assert on_cpu == ["warpclean.kernels.tracking", "newton._src.solvers.mujoco.kernels",
                      "newton._src.sim.articulation"]  # the CPU steps MuJoCo C: no mujoco-warp module
    on_gpu = kernel_cache.modules_to_preload("cuda:0", registered)
    assert on_gpu == on_cpu + ["mujoco_warp._src.forward"]  # rendering and SDF collisions are never launched


@pytest.mark.slow  # compiles the preloaded modules into an empty cache (about 20 s on 2 cores)
def test_preload_fills_an_empty_cache(monkeypatch, tmp_path):
    monkeypatch.setattr(wp.config, "kernel_cache_dir", str(tmp_path))
    from warp._src.context import user_modules

    for module in user_modules.values():  # forget what this process loaded from the real cache
        monkeypatch.setattr(module, "execs", {})
    names = kernel_cache.preload_kernels("cpu", max_workers=2)
    assert "warpclean.kernels.tracking" in names and "warpclean.kernels.penetration" in names
    assert kernel_cache.kernels_cached("cpu") is True
