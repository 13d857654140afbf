"""Optional dependencies: a command whose extra is not installed says which pip install brings it, in one line."""

import pytest

pytestmark = pytest.mark.slow  # the whole module: a CLI run in a subprocess


def test_batch_without_ray_says_which_install_brings_it(tmp_path):
    """In an install without the `batch` extra: one line naming the pip install, exit 2, no output folder."""
    import subprocess
    import sys

    clips = tmp_path / "clips"
    clips.mkdir()
    (clips / "a.usda").write_text("#usda 1.0\n")
    code = ("import sys; sys.modules['ray'] = None  # as if ray were not installed\n"
            "from warpclean.cli import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-c", code, "batch", str(clips), "-o", str(tmp_path / "out")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["warpclean batch: needs Ray: pip install 'warpclean[batch]'"]
    assert not (tmp_path / "out").exists()
