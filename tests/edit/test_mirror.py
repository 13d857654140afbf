"""Mirroring a clip: its bodies are the reflected clip's, sides swapped, and mirroring twice gives it back."""

import numpy as np
import pytest

from test_ground_feet import random_motion
from warpclean import HUMANOID
from warpclean.clip import Clip
from warpclean.edit.mirror import mirror_clip, mirror_pairs, reflect_quat
from warpclean.kinematics import body_transforms


def rotation_matrix(q):
    x, y, z, w = np.moveaxis(np.asarray(q, np.float64), -1, 0)
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)


def test_the_mirrored_bodies_are_the_reflected_ones_with_sides_swapped():
    rng = np.random.default_rng(4)
    clip = Clip(30.0, [random_motion(rng, "a", 25)])
    mirrored = mirror_clip(clip)
    pos, rot = body_transforms(clip.characters[0])
    mpos, mrot = body_transforms(mirrored.characters[0])
    partner = mirror_pairs(HUMANOID)
    flip = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(mpos[:, partner], pos @ flip, atol=1e-9)
    np.testing.assert_allclose(rotation_matrix(mrot[:, partner]), flip @ rotation_matrix(rot) @ flip, atol=1e-9)
    twice = mirror_clip(mirrored).characters[0]
    np.testing.assert_allclose(twice.joint_rot_b, clip.characters[0].joint_rot_b, atol=1e-12)
    np.testing.assert_allclose(twice.root_pos_w, clip.characters[0].root_pos_w, atol=1e-12)
    np.testing.assert_array_equal(body_transforms(clip.characters[0])[0], pos)  # the input is left as it was


def test_reflect_quat_is_the_reflected_rotation_matrix():
    q = np.random.default_rng(2).normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    flip = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(rotation_matrix(reflect_quat(q)), flip @ rotation_matrix(q) @ flip, atol=1e-12)


def test_a_character_without_a_partner_is_refused():
    import dataclasses

    lone = dataclasses.replace(HUMANOID, bodies=[b for b in HUMANOID.bodies if b.name != "right_foot"])
    with pytest.raises(ValueError, match="left_foot has no right_foot"):
        mirror_pairs(lone)
