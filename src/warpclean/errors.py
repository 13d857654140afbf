"""The one error type for bad input: the CLI prints it as one line and exits with code 2."""

from __future__ import annotations

import os


class InputError(Exception):
    """Bad input (a missing or malformed file, NaN frames, a skeleton that does not match, ...).

    `str(err)` is the single line the user sees: "<file>: <problem>".
    """

    def __init__(self, path: str | os.PathLike | None, problem: str):
        self.path = None if path is None else os.fspath(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)
