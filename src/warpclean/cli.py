"""`warpclean` command line: one subcommand per module in warpclean.commands, each thin over the library."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from .errors import InputError

# Subcommand modules, in the order --help lists them. Each defines `register(subparsers)` that adds its parser and
# sets `func(args) -> int`.
COMMANDS = ["demo", "import_", "compose", "export", "analyze", "corrupt", "kick_ball", "clean", "key", "reclean",
            "prior", "batch", "review", "report", "render"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="warpclean", description="Physics-based cleanup of captured motion.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"warpclean.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/warpclean/warp"))
    parser = build_parser()
    args = parser.parse_args(argv)
    return run_command(args.func, args)


def run_command(func, args) -> int:
    """Run a subcommand; bad input becomes one line on stderr and exit code 2."""
    os.environ.setdefault("WARP_CACHE_PATH", os.path.expanduser("~/.cache/warpclean/warp"))
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no start-up banner or module-load lines on stdout (Warp 1.19)
    try:
        return int(func(args) or 0)
    except InputError as err:
        print(f"warpclean {args.command}: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"warpclean {args.command}: interrupted", file=sys.stderr)
        return 130
