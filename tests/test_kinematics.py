import numpy as np

from warpclean import HUMANOID, quat
from warpclean.clip import CharacterMotion
from warpclean.kinematics import body_transforms


def fk_reference(motion: CharacterMotion) -> tuple[np.ndarray, np.ndarray]:
    ch = motion.character
    t, nb = motion.frames, ch.body_count
    pos, rot = np.zeros((t, nb, 3)), np.zeros((t, nb, 4))
    pos[:, 0], rot[:, 0] = motion.root_pos_w, quat.normalize(motion.root_rot_w)
    for b in range(1, nb):
        p = ch.parents[b]
        pos[:, b] = pos[:, p] + quat.rotate(rot[:, p], ch.offsets[b])
        rot[:, b] = quat.mul(rot[:, p], motion.joint_rot_b[:, b])
    return pos, rot


def test_forward_kinematics_matches_numpy(device):
    rng = np.random.default_rng(123)
    t, nb = 64, HUMANOID.body_count
    motion = CharacterMotion("a", rng.normal(size=(t, 3)), quat.normalize(rng.normal(size=(t, 4))),
                             quat.normalize(rng.normal(size=(t, nb, 4))))
    pos, rot = body_transforms(motion, device)
    ref_pos, ref_rot = fk_reference(motion)
    np.testing.assert_allclose(pos, ref_pos, atol=2e-5)
    # q and -q are the same rotation
    dots = np.abs(np.sum(rot * ref_rot, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-5)


def test_rest_pose_is_t_pose():
    pos = HUMANOID.rest_positions
    names = HUMANOID.body_names
    assert pos[names.index("left_hand"), 1] > 0.7 and pos[names.index("right_hand"), 1] < -0.7
    assert abs(HUMANOID.total_mass - 50.05) < 0.05
    assert HUMANOID.joint_dof_count == 28
