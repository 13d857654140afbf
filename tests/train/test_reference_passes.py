"""train.reference_passes: the passes in their order, each only where the config turns it on, the clip itself where
none changes it."""

import numpy as np

from warpclean.analysis.artifacts import analyze
from warpclean.demos.step_reach import CleanDemoConfig, make_demo_clip
from warpclean.edit.corrupt import CorruptConfig, corrupt_clip
from warpclean.edit.depenetrate import depenetrate_arms
from warpclean.edit.smoothing import smooth_clip
from warpclean.train.config import CleanConfig
from warpclean.train.reference_passes import reference_clip


def test_no_pass_leaves_the_clip_itself():
    demo = make_demo_clip(CleanDemoConfig())
    target, records = reference_clip(demo, analyze(demo, "cpu"), CleanConfig(device="cpu"), "cpu")
    assert target is demo and all(v is None for v in records.values())


def test_the_passes_run_in_order_low_pass_before_the_arms():
    demo = make_demo_clip(CleanDemoConfig())
    bad = corrupt_clip(demo, CorruptConfig(arm_penetration_m=0.05, jitter_rad=0.02, device="cpu"))
    cfg = CleanConfig(device="cpu", smooth_reference_s=0.1, depenetrate_arms=True)
    target, records = reference_clip(bad, analyze(bad, "cpu"), cfg, "cpu")
    want, _ = depenetrate_arms(smooth_clip(bad, 0.1))
    np.testing.assert_array_equal(target.characters[0].joint_rot_b, want.characters[0].joint_rot_b)
    assert records["depenetration"] is not None and records["stance_hold"] is None and records["foot_lock"] is None
