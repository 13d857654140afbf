"""What a non-editable install of warpclean ships."""


def test_every_package_is_listed_in_pyproject():
    """A non-editable install ships only the packages pyproject lists: every folder of src/warpclean with an
    __init__.py must be there (warpclean.train once was not)."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    src = root / "src"
    found = {".".join(p.parent.relative_to(src).parts) for p in (src / "warpclean").rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
