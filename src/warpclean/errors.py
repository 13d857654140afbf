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


class SettingError(InputError, ValueError):
    """A setting out of its range, found by a config's own check (`__post_init__`): one line and exit code 2 at the
    command line, and a ValueError to a caller of the API."""

    def __init__(self, problem: str):
        super().__init__(None, problem)
