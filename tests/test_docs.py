"""The documentation builds from the repository with warnings as errors: a broken
reference, a malformed docstring or a documented object without a docstring fails."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("html")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-n",
            "-W",
            "-q",
            "-b",
            "html",
            str(ROOT / "docs"),
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return out


def test_docs_build_without_warnings(built: Path) -> None:
    assert (built / "api.html").exists()


def test_docs_load_no_script_from_the_network_and_render_math(built: Path) -> None:
    """The site works offline: every script is the site's own, MathJax among them, and
    the pages that carry formulas have math elements for it."""
    pages = list(built.rglob("*.html"))
    for page in pages:
        for src in re.findall(r"<script[^>]*\ssrc=\"([^\"]+)\"", page.read_text()):
            assert "://" not in src and not src.startswith("//"), (page.name, src)
    assert (built / "_static" / "mathjax" / "tex-chtml.js").exists()
    for name in ("api.html", "physics.html", "index.html"):
        assert 'class="math' in (built / name).read_text(), name


def test_every_study_is_in_the_gallery(built: Path) -> None:
    page = (built / "gallery.html").read_text()
    for script in sorted((ROOT / "studies").glob("*.py")):
        assert f"studies/{script.name}" in page, script.name


def test_validation_record_is_split_into_pages(built: Path) -> None:
    pages = sorted((built / "validation").glob("*.html"))
    assert len(pages) >= 8
    assert all(p.stat().st_size < 250_000 for p in pages)
