"""Reference low-pass: a Gaussian low-pass over time on a clip's root path and every joint rotation, before training.

A video capture's joints jitter frame to frame; a tracking policy follows part of that into the PD targets, and the
refined clip comes out jerkier than the performance (the suite: 1.3x the clean clip's jitter where 0.02 rad of
joint noise went in). Rotations are low-passed as unit quaternions kept in one hemisphere along time, component by
component and normalised again: exact to second order in the rotation's spread over the window, which at the
widths meant here (a tenth of a second) is a few degrees. A revolute joint's quaternions share its axis, so their
average turns about it too.
"""

from __future__ import annotations

from .. import quat
from ..clip import Clip
from ..curves import lowpass_frames


def smooth_clip(clip: Clip, fwhm_s: float) -> Clip:
    """A copy of `clip` with every character's root position and root and joint rotations low-passed by a Gaussian
    of full width at half maximum `fwhm_s` (ends point-reflected, keeping their speed); `fwhm_s` <= 0 returns an
    unchanged copy."""
    out = clip.copy()
    if fwhm_s <= 0:
        return out
    fps = float(clip.fps)
    for m in out.characters:
        # ends point-reflected: the clip's first frame keeps its pose and speed, where an episode from frame 0 starts
        m.root_pos_w[:] = lowpass_frames(m.root_pos_w, fps, fwhm_s, keep_trend=True)
        m.root_rot_w[:] = quat.normalize(lowpass_frames(quat.continuous(m.root_rot_w), fps, fwhm_s, keep_trend=True))
        m.joint_rot_b[:] = quat.normalize(lowpass_frames(quat.continuous(m.joint_rot_b), fps, fwhm_s,
                                                         keep_trend=True))
    return out
