"""bench_reference_passes end to end on one suite input: its table has the three passes, and the arm depenetration
takes the compound walk's arms out of the body and its pose towards the clean clip, the foot lock its planted feet's
slip."""
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import bench_reference_passes as brp  # noqa: E402
from conftest import DEEPMIMIC, needs_shared  # noqa: E402


@needs_shared(DEEPMIMIC / "humanoid3d_walk.txt")
def test_one_run_of_the_reference_passes(tmp_path):
    assert brp.main(["--runs", "walk_all", "--widths", "0.1", "--configs", "passes_lock", "--out", str(tmp_path)]) == 0
    row = json.loads((tmp_path / "reference_passes.json").read_text())["rows"][0]
    assert row["run"] == "walk_all" and set(row) >= {"stance_hold", "smoothing", "depenetration", "foot_lock"}
    dp = row["depenetration"]
    assert dp["self_penetration_max_cm"]["input"] > 5.0 > 1.0 > dp["self_penetration_max_cm"]["turned_smoothed_input"]
    assert dp["mpjpe_rr_cm"]["turned_smoothed_input"] < dp["mpjpe_rr_cm"]["smoothed_input"] - 0.5
    assert dp["mpjpe_rr_cm"]["turned_clean"] < 0.05  # the clean walk's arms are not in its body: nothing moves
    lock = row["foot_lock"]["skate_on_clean_stances_m_s"]
    assert lock["locked"] < 0.5 * lock["passed"]  # the passed walk's feet still wander in their stances; locked not
    refs = row["configs"]
    assert set(refs) == {"defaults", "passes_lock"}  # the defaults only bridge pops: the input's own figures
    assert refs["defaults"]["mpjpe_rr_cm"] == dp["mpjpe_rr_cm"]["input"]
    assert refs["passes_lock"]["self_penetration_max_cm"] < 1.0 and refs["passes_lock"]["jitter_x_clean"] < 1.0
    assert "Arm depenetration" in (tmp_path / "reference_passes.md").read_text()
