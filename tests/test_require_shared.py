"""WARPCLEAN_REQUIRE_SHARED=1 turns a missing ../shared/ file from a skip into a failure."""

import subprocess
import sys
from pathlib import Path

import pytest

TEST = '''
from pathlib import Path
from conftest import needs_shared

@needs_shared(Path("/nonexistent/shared/clip.txt"))
def test_reads_shared(tmp_path):
    assert tmp_path.exists()
'''


def run(tmp_path, require: str):
    (tmp_path / "test_probe.py").write_text(TEST)
    tests = Path(__file__).resolve().parent
    env = {"WARPCLEAN_REQUIRE_SHARED": require, "PYTHONPATH": str(tests), "PATH": "/usr/bin:/bin"}
    import os

    env = {**os.environ, **env}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
                           "--confcutdir", str(tests), str(tmp_path / "test_probe.py")], capture_output=True,
                          text=True, env=env, cwd=tmp_path)


@pytest.mark.slow
def test_missing_shared_file_skips_by_default_and_fails_when_required(tmp_path):
    skipped = run(tmp_path, "0")
    assert skipped.returncode == 0 and "1 skipped" in skipped.stdout
    failed = run(tmp_path, "1")
    assert failed.returncode == 1 and "1 failed" in failed.stdout and "WARPCLEAN_REQUIRE_SHARED=1" in failed.stdout
