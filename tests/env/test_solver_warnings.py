"""SimCfg.warn_linesearch_limit: mujoco-warp's per-step print when a world's line search stops at its cap is off by
default; the overflows that drop contacts still print."""

import pytest
from mujoco_warp import OverflowType

from warpclean.env.config import SimCfg
from warpclean.env.scene import build_scene


def settle(warn: bool):
    """Two overlapping characters dropped on the ground with a one-iteration line search (it hits its cap)."""
    scene = build_scene(1, 2, SimCfg(use_mujoco_cpu=False, ls_iterations=1, warn_linesearch_limit=warn),
                        device="cpu", spacing=0.3)
    for _ in range(3):
        scene.simulate()
    return scene


@pytest.mark.slow
@pytest.mark.parametrize("warn", [False, True], ids=["quiet", "warn"])
def test_the_line_search_limit_prints_only_when_asked(warn, capfd):
    scene = settle(warn)
    mask = int(scene.solver.mjw_model.opt.warn_overflow)
    assert bool(mask & OverflowType.LS_ITERATIONS) == warn
    # everything else mujoco-warp warns about stays on (narrowphase overflow: contacts lost)
    assert mask | int(OverflowType.LS_ITERATIONS) == int(OverflowType.ALL)
    printed = capfd.readouterr().out
    assert ("linesearch iterations limit reached" in printed) == warn
