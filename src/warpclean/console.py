"""Messages to the user on stderr (stdout is the command's result: the refined clip's line, tables)."""

from __future__ import annotations

import sys


def eprint(*args) -> None:
    print(*args, file=sys.stderr, flush=True)
