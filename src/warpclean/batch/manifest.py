"""The batch's inputs and its record: the clips to clean (a folder, or a list file) and OUT_DIR/manifest.json
(clip -> status, attempts, wall time, error, result paths), which a re-run reads to skip finished clips."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..atomic import write_text_atomic
from ..errors import InputError

MANIFEST = "manifest.json"
CLIP_SUFFIXES = (".usda", ".usdc", ".usd")


def find_clips(spec: str | os.PathLike) -> dict[str, Path]:
    """Clip name (file stem) -> path, from a folder (its .usda/.usdc/.usd files) or a text file of paths (one per
    line, # comments, relative to the list's folder)."""
    spec = Path(spec)
    if spec.is_dir():
        paths = sorted(p for p in spec.iterdir() if p.suffix.lower() in CLIP_SUFFIXES and p.is_file())
    elif spec.is_file():
        lines = [ln.split("#", 1)[0].strip() for ln in spec.read_text().splitlines()]
        paths = [(spec.parent / ln) for ln in lines if ln]
        for p in paths:
            if not p.is_file():
                raise InputError(spec, f"listed clip {p} not found")
    else:
        raise InputError(spec, "neither a folder of clips nor a list file")
    clips: dict[str, Path] = {}
    for p in paths:
        if p.stem in clips:
            raise InputError(spec, f"two clips named {p.stem!r} ({clips[p.stem]} and {p}): names must be unique")
        clips[p.stem] = p.resolve()
    if not clips:
        raise InputError(spec, "no clips (.usda/.usdc/.usd) found")
    return clips


def load_manifest(out_dir: Path) -> dict:
    path = out_dir / MANIFEST
    if not path.is_file():
        return {"clips": {}}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise InputError(path, f"manifest is not JSON ({err}); move it away to start over") from None


def write_manifest(out_dir: Path, manifest: dict) -> None:
    write_text_atomic(out_dir / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def is_finished(entry: dict | None, source: Path, out_dir: Path) -> bool:
    """Done earlier, from the same source file, and its refined clip and result still there."""
    return (entry is not None and entry.get("status") == "done" and entry.get("source") == str(source)
            and all((out_dir / entry[k]).is_file() for k in ("refined", "result")))
