"""`warpclean key`: write an animator's key layer (KEYS.usda) from the command line or from a DCC edit.

Command-line keys come in groups, read left to right: `--frame F` starts a group at clip frame F, each `--joint`
after it keys that joint at F, and a later `--frame` starts the next group. `--character NAME` (needed only for
clips with several characters) applies to the groups after it.

    warpclean key REFINED.usda --frame 40 --joint right_shoulder=0,-20,60 --joint right_elbow=45 \\
                               --frame 70 --joint right_knee=30 -o KEYS.usda
    warpclean key --from-dcc EDITED.usda --base REFINED.usda -o KEYS.usda
"""

from __future__ import annotations

import argparse

EPILOG = """\
key groups:  --frame F --joint NAME=VALUES [--joint NAME=VALUES ...] [--frame F2 --joint ...]
  VALUES: for a spherical joint three Euler angles X,Y,Z in degrees (intrinsic X then Y then Z, the joint's local
  frame, as the joint's limits are given); for a revolute joint (knees, elbows) one angle about its axis in degrees.
  Angles outside the joint's limits are refused.
joints: abdomen, neck, right/left_shoulder, right/left_elbow, right/left_hip, right/left_knee, right/left_ankle.
--from-dcc: every frame and joint where EDITED differs from --base by more than --tolerance degrees becomes a key
  (the edited rotation); root edits cannot be keyed and are reported. EDITED must keep the frames (fps, time codes)
  and characters; a DCC may rename and re-root them (Blender names a character after its armature): they pair with
  the base's by skeleton, and several renamed ones by their root paths."""


class _InOrder(argparse.Action):
    """Record --frame/--joint/--character in the order given, so that joints belong to the frame before them."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = list(getattr(namespace, "key_items", None) or [])
        items.append((self.dest, values))
        namespace.key_items = items


def register(sub) -> None:
    p = sub.add_parser("key", help="write a key layer (joint rotations at chosen frames) for `warpclean reclean`",
                       description="Write KEYS.usda: keyed joint rotations at chosen frames of a clip, as time "
                                   "samples in a layer of their own, from the command line or from a clip edited "
                                   "in a DCC.", epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("clip", metavar="REFINED.usda", nargs="?", help="the clip the keys are for")
    p.add_argument("--frame", type=int, action=_InOrder, metavar="F", help="start a key group at frame F")
    p.add_argument("--joint", action=_InOrder, metavar="NAME=VALUES", help="key a joint at the group's frame")
    p.add_argument("--character", action=_InOrder, metavar="NAME", help="character of the following groups")
    p.add_argument("--from-dcc", metavar="EDITED.usda", help="take the keys from an edited copy of the clip")
    p.add_argument("--base", metavar="REFINED.usda", help="with --from-dcc: the clip before the edit (default: the "
                                                          "positional clip)")
    p.add_argument("--tolerance", type=float, default=0.5, metavar="DEG",
                   help="with --from-dcc: smallest joint change that is a key, degrees (default 0.5)")
    p.add_argument("-o", "--output", required=True, metavar="KEYS.usda", help="key layer to write")
    p.add_argument("--force", action="store_true", help="overwrite an existing key layer")
    p.set_defaults(func=run, key_items=None)


def parse_joint(text: str) -> tuple[str, tuple[float, ...]]:
    """'right_shoulder=10,0,-30' -> ('right_shoulder', (10.0, 0.0, -30.0))."""
    from ..errors import InputError

    name, sep, values = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        return name.strip(), tuple(float(v) for v in values.split(","))
    except ValueError:
        raise InputError(None, f"--joint {text!r}: expected NAME=DEG or NAME=X,Y,Z (degrees)") from None


def key_entries(items) -> list[tuple[str | None, int, str, tuple[float, ...]]]:
    """(character, frame, joint, degrees) per --joint, from the options in their order."""
    from ..errors import InputError

    entries, frame, character, joints_in_group = [], None, None, 0
    for kind, value in items or []:
        if kind == "character":
            character = value
        elif kind == "frame":
            if frame is not None and joints_in_group == 0:
                raise InputError(None, f"--frame {frame} has no --joint after it")
            frame, joints_in_group = value, 0
        else:
            if frame is None:
                raise InputError(None, f"--joint {value} comes before any --frame")
            entries.append((character, frame, *parse_joint(value)))
            joints_in_group += 1
    if frame is not None and joints_in_group == 0:
        raise InputError(None, f"--frame {frame} has no --joint after it")
    return entries


def run(args) -> int:
    from ..atomic import check_output_path
    from ..clip import pair_characters
    from ..errors import InputError
    from ..io.usd_clip import load_clip
    from ..keys import keys_from_edit, keys_from_values, root_edit_frames, save_keys

    check_output_path(args.output, args.force)
    if args.from_dcc:
        if args.key_items:
            raise InputError(None, "--from-dcc takes its keys from the edit: no --frame/--joint with it")
        base_path = args.base or args.clip
        if base_path is None:
            raise InputError(None, "--from-dcc needs --base REFINED.usda (the clip before the edit)")
        edited, base = load_clip(args.from_dcc), load_clip(base_path)
        layer = keys_from_edit(edited, base, args.tolerance)
        for mine, theirs in pair_characters(edited, base):
            if mine.name != theirs.name:
                print(f"{args.from_dcc}: character {mine.name!r} is the base's {theirs.name!r} (same skeleton)")
        moved = root_edit_frames(edited, base, args.tolerance)
        if moved:
            print(f"warning: the edit moves or turns the root at {len(moved)} frame(s) (first {moved[0]}): root "
                  "motion is not keyed (the simulation decides it)")
    else:
        if args.clip is None:
            raise InputError(None, "give the clip to key (REFINED.usda) or --from-dcc EDITED.usda")
        clip = load_clip(args.clip)
        layer = keys_from_values(clip, key_entries(args.key_items), args.clip)
        layer.source = args.clip
    save_keys(layer, args.output, force=args.force)
    frames = layer.keyed_frames()
    joints = sorted({j for joints in layer.keys.values() for j in joints})
    print(f"wrote {args.output}: {layer.key_count()} key(s) of {', '.join(joints)} at {len(frames)} frame(s) "
          f"({frames.min()}..{frames.max()})")
    return 0
