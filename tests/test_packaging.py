"""The wheel ships every subpackage and the model library (pyproject lists them explicitly)."""

from fnmatch import fnmatch
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the tomli backport (a dependency there)
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent


def _setuptools():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_subpackage_is_listed():
    listed = set(_setuptools()["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "mbkin").rglob("__init__.py")}
    assert found - listed == set()


def test_every_model_file_is_package_data():
    cfg = _setuptools()
    assert cfg["package-dir"]["mbkin._models"] == "models"
    globs = cfg["package-data"]["mbkin._models"]
    files = [p.name for p in (ROOT / "models").iterdir() if p.is_file()]
    assert len(files) >= 6
    assert [f for f in files if not any(fnmatch(f, g) for g in globs)] == []


def test_the_wheel_is_typed():
    # PEP 561: the py.typed marker ships in the wheel, so that mypy reads mbkin's hints
    assert (ROOT / "mbkin" / "py.typed").is_file()
    assert "py.typed" in _setuptools()["package-data"]["mbkin"]
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert cfg["tool"]["mypy"]["python_version"] == "3.10"
    assert any(d.startswith("mypy") for d in cfg["project"]["optional-dependencies"]["dev"])
