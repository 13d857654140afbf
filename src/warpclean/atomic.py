"""Atomic output: write to a temporary file beside the target, then rename, so no partial file is ever left."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import InputError


def check_output_path(path: str | os.PathLike, force: bool = False) -> Path:
    """Refuse an existing output unless `force`; refuse an output whose folder does not exist."""
    path = Path(path)
    if path.exists() and not force:
        raise InputError(path, "output exists (pass --force to overwrite)")
    if not path.parent.exists():
        raise InputError(path, f"output folder {path.parent} does not exist")
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path with the same suffix in the target's folder; rename it onto `path` on success."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; an output should get the usual permissions
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
