"""Every public package has a page in the API reference (mkdocs.yml, docs/api/)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INTERNAL = {"cli", "demos", "apps"}  # the command line and applications: documented in docs/


def test_every_public_package_is_in_the_api_reference():
    nav = (ROOT / "mkdocs.yml").read_text()
    packages = sorted(
        p.name
        for p in (ROOT / "src" / "kineverse").iterdir()
        if (p / "__init__.py").is_file() and p.name not in INTERNAL
    )
    for name in packages:
        page = ROOT / "docs" / "api" / f"{name}.md"
        assert page.is_file() and f"::: kineverse.{name}" in page.read_text(), (
            f"add docs/api/{name}.md ('::: kineverse.{name}') and a nav entry in mkdocs.yml"
        )
        assert f"api/{name}.md" in nav, f"add api/{name}.md to the nav of mkdocs.yml"


def test_the_api_reference_builds_without_warnings(tmp_path):
    """What CI runs (`mkdocs build --strict`): a docstring griffe cannot read fails here."""
    import subprocess
    import sys

    import pytest

    pytest.importorskip("mkdocstrings")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
