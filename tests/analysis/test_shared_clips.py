"""Imported real mocap reads as clean: the foundation's acceptance checks on the shared DeepMimic clips."""

import pytest

from conftest import DEEPMIMIC, needs_shared
from warpclean.analysis.artifacts import analyze
from warpclean.io.deepmimic import load_deepmimic


@needs_shared(DEEPMIMIC)
@pytest.mark.parametrize("name", ["walk", "run", "jog"])
def test_clean_locomotion_has_no_self_penetration(name):
    clip = load_deepmimic(DEEPMIMIC / f"humanoid3d_{name}.txt")
    s = analyze(clip, device="cpu").to_json()["summary"]
    assert s["self_penetration_max_m"] < 0.02
    assert 0.75 < s["root_height_min_m"] and s["root_height_max_m"] < 0.95
    # (ground penetration is not asserted: DeepMimic's run dips the swing foot 6-7 cm under the floor just
    # before heel strike, in the data itself)
