"""benchmarks/rollout_breakdown.py: the per-step table of where a playback leaves its reference."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from rollout_breakdown import breakdown  # noqa: E402

from warpclean.demos.step_reach import make_demo_clip  # noqa: E402
from warpclean.retime import resample  # noqa: E402
from warpclean.kinematics import body_transforms  # noqa: E402


def test_breakdown_names_the_body_that_is_off_and_the_three_heights():
    clip = make_demo_clip()
    ref, _ = body_transforms(resample(clip, 30.0).characters[0], "cpu")
    names = clip.characters[0].character.body_names
    sim = ref.copy()
    sim[:, :, 2] += 0.1  # the whole body 10 cm up ...
    hand = names.index("right_hand")
    sim[20:, hand, 0] += 0.5  # ... and the right hand 0.5 m off from step 20 on
    relaxed = np.linspace(0.0, 1.0, ref.shape[0])
    clean = clip.copy()
    clean.characters[0].root_pos_w = clean.characters[0].root_pos_w + np.array([0.0, 0.0, -0.05])
    rows = breakdown(sim, relaxed, clip, clean, 30.0)
    assert len(rows) == ref.shape[0]
    early, late = rows[5], rows[30]
    assert early["worst"][0][1] == approx(0.1)
    assert late["worst"][0][0] == "right_hand"
    assert late["worst"][0][1] == approx(np.hypot(0.1, 0.5))
    assert late["relaxed_m"] == approx(relaxed[30])
    z = late["pelvis_z_m"]
    assert z["sim"] - z["reference"] == approx(0.1)
    assert z["reference"] - z["clean"] == approx(0.05)
    assert late["feet_z_m"]["sim"][0] - late["feet_z_m"]["reference"][0] == approx(0.1)


def approx(v):
    return pytest.approx(v, abs=2e-6)  # FK runs in float32
