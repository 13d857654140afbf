"""The passes a cleanup runs on its reference before training, in their order: the capture's pops bridged, then,
each where `CleanConfig` turns it on, the ground level taken out of the root, the low-pass over time, the stance
hold, the foot lock, the characters moved apart, the arms turned out of the bodies. `clean()` and the tracking
prior's training both take their references from here, so a prior learns on references made as the per-clip job
makes them.

The before table of a cleanup still measures the input as it was; each pass's record goes into result.json.
"""

from __future__ import annotations

import numpy as np

from ..clip import Clip
from ..console import eprint
from .config import CleanConfig


def repaired_reference_clip(clip: Clip, report, quiet: bool) -> Clip:
    """`clip` with its pops (`report.pop_flags()`) bridged (`analysis.pops.repair_pops`), saying which frames."""
    flags = report.pop_flags()
    if not flags.any():
        return clip
    from ..analysis.pops import frames_text, repair_pops

    if not quiet:
        for c, name in enumerate(report.characters):
            frames = np.flatnonzero(flags[:, c])
            if frames.size:
                eprint(f"reference: {name}'s {frames.size} popping frames ({frames_text(frames)}) bridged from "
                       "their neighbours (capture glitches)")
    return repair_pops(clip, flags)


def separated_reference_clip(clip: Clip, cfg, device, quiet: bool) -> tuple[Clip, dict]:
    """`clip` with its characters moved apart where they overlap (`warpclean.edit.separate`), saying how far."""
    from ..edit.separate import separate_characters

    out, report = separate_characters(clip, cfg, device)
    summary = report.to_json()
    if not quiet:
        moved = ", ".join(f"{m.name} up to {d * 100:.1f} cm" for m, d in zip(clip.characters, summary["offset_max_m"]))
        eprint(f"reference: characters moved apart sideways on {summary['frames_moved_1cm']} frames ({moved}): "
               f"inter-character depth {summary['inter_depth_before_max_m'] * 100:.1f} -> "
               f"{summary['inter_depth_after_max_m'] * 100:.1f} cm")
    return out, summary


def reference_clip(clip: Clip, before, cfg: CleanConfig, device, quiet: bool = True) -> tuple[Clip, dict]:
    """The clip a cleanup of `clip` tracks, from `clip` and its analysis `before`, and what each pass did
    ({"ground_align", "stance_hold", "foot_lock", "separation", "depenetration"}: None where a pass is off).
    Returns `clip` itself where no pass changes it."""
    target = repaired_reference_clip(clip, before, quiet) if cfg.repair_pops else clip
    records = {"ground_align": None, "stance_hold": None, "foot_lock": None, "separation": None,
               "depenetration": None}
    if cfg.align_ground:  # heights from the input's analysis: the pops' repair and the smoothing hardly move them
        from ..edit.ground_align import align_ground

        target, records["ground_align"] = align_ground(target, before.lowest_point_m)
        if not quiet:
            moved = ", ".join(f"{m.name} {d * 100:+.1f} cm"
                              for m, d in zip(clip.characters, records["ground_align"]["offset_mean_m"]))
            eprint(f"reference: the ground level taken out of the root height (mean {moved})")
    if cfg.smooth_reference_s > 0:  # before the stance hold, which then reads feet without the jitter
        from ..edit.smoothing import smooth_clip

        target = smooth_clip(target, cfg.smooth_reference_s)
    if cfg.hold_stance_feet:
        from ..edit.stance_hold import hold_stance_feet

        target, records["stance_hold"] = hold_stance_feet(target)
        if not quiet:
            moved = ", ".join(f"{m.name} {d * 100:.0f} cm"
                              for m, d in zip(clip.characters, records["stance_hold"]["offset_max_m"]))
            eprint(f"reference: the root's drift against the planted feet taken out (at most {moved})")
    if cfg.lock_feet:  # after the stance hold: what is left of a planted foot's slip is its own
        from ..edit.foot_lock import lock_feet

        target, records["foot_lock"] = lock_feet(target)
        if not quiet:
            def largest(c):
                return max((f["max_offset_m"] for f in c["feet"].values()), default=0.0) * 100

            moved = ", ".join(f"{c['name']} {largest(c):.1f} cm" for c in records["foot_lock"]["characters"])
            eprint(f"reference: the planted feet held still (offsets at most {moved})")
    if cfg.separation.enabled and len(clip.characters) > 1:
        target, records["separation"] = separated_reference_clip(target, cfg.separation, device, quiet)
    if cfg.depenetrate_arms:  # after the low-pass, which would shave the turn's peaks back into the body,
        # and the characters' separation, which may leave an arm nothing to turn out of
        from ..edit.depenetrate import DepenetrateCfg, depenetrate_arms

        target, records["depenetration"] = depenetrate_arms(target, DepenetrateCfg(device=device),
                                                             progress=not quiet)
        if not quiet:
            def deepest(c, k):
                return max((a["depth_max_m"][k] for a in c["arms"].values()), default=0.0) * 100

            moved = ", ".join(f"{c['name']} {deepest(c, 'before'):.1f} -> {deepest(c, 'after'):.1f} cm"
                              for c in records["depenetration"]["characters"])
            eprint(f"reference: the arms turned out of the body (deepest arm penetration {moved})")
    return target, records
