"""Animator keys: a layer of joint rotations at chosen frames (`layer`), its USD file (`io`), its blend into a clip
and the re-clean's weights (`blend`); the re-clean itself (`reclean`, `key_correction`) imports this package face.

Key layer file (`KEYS.usda`), a stage of its own (sparse samples over `SkelAnimation.rotations` cannot work: that
attribute is one array over all joints, and a stronger layer's samples replace the whole animation)::

    #usda 1.0  (defaultPrim "Keys", timeCodesPerSecond = framesPerSecond = the clip's fps, upAxis Z)
    def Scope "Keys" (customData = {dictionary warpclean = {formatVersion, kind = "keys", clip, clipFrames,
                                                             string[] skeleton = HUMANOID.joint_paths}})
        def Scope "<character>"
            custom quatf warpclean:key:<joint>.timeSamples = {frame: (w, x, y, z), ...}   # keyed frames only

A key is the joint's local rotation (child body in its parent's frame), w x y z at the USD boundary, x y z w here.
Only driven joints (spherical and revolute) can be keyed: the root's motion is the simulation's to find.

Blending (`blend_keys`): per keyed joint, the clip's rotation is SLERPed towards the key pose with weight
w(d) = (1 + cos(pi d / h)) / 2 for |d| < h frames from a key (h = window / 2 * fps), 0 beyond; overlapping windows
take the max weight; between two keys of one joint the key pose is the SLERP of the two (linear in the frame), before
the first and after the last it is that key. Joints without keys and frames outside every window are left exactly as
they were. Frames are integers, 0 .. T-1 of the keyed clip.
"""

from __future__ import annotations

from .blend import (blend_keys, blend_weights, displaced_stance_feet, inside_windows, key_errors_deg, key_frame_weight,
                    key_pose, key_pose_weight, key_start_weight, window_weight)
from .io import check_keys, keys_for_clip, load_keys, save_keys
from .layer import (FORMAT_VERSION, FRAME_TOLERANCE, KEY_PREFIX, KEYS_PRIM, LIMIT_SLACK_RAD, JointKeys, KeyLayer,
                    key_rotation, keyable_joints, keys_from_edit, keys_from_values, root_edit_frames)

__all__ = ["window_weight", "key_pose", "blend_weights", "blend_keys", "displaced_stance_feet", "inside_windows",
           "key_frame_weight", "key_pose_weight", "key_start_weight", "key_errors_deg", "save_keys", "load_keys",
           "check_keys", "keys_for_clip", "FORMAT_VERSION", "KEYS_PRIM", "KEY_PREFIX", "FRAME_TOLERANCE",
           "LIMIT_SLACK_RAD", "JointKeys", "KeyLayer", "keyable_joints", "key_rotation", "keys_from_values",
           "keys_from_edit", "root_edit_frames"]
