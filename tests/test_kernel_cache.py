"""The first-run notice: the kernel cache is read for our tracking kernels on the device in use."""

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
