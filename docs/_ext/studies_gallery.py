"""Sphinx extension: the gallery of the studies (``docs/gallery.md``, written at build).

Each script of ``studies/`` is one entry: its docstring's first line as the title, the
figures it writes into ``docs/figures`` (its ``FIGURE_FILES``, read without importing
the script) and the rest of its docstring, which gives the runtime and the commands.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parents[1]
STUDIES = DOCS.parent / "studies"
PAGE = DOCS / "gallery.md"


def _figure_files(tree: ast.Module) -> tuple[str, ...]:
    for node in tree.body:
        if isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == "FIGURE_FILES" for t in targets):
                assert node.value is not None
                return tuple(ast.literal_eval(node.value))
    return ()


def gallery() -> str:
    """The gallery page, as MyST Markdown."""
    parts = [
        "# Gallery of the studies\n",
        "Each script in `studies/` makes one figure or sweep; its data are committed under\n"
        "`docs/data`, so the plotting steps redraw a figure in seconds. The text under each\n"
        "figure is the script's own docstring: what it computes, how long it takes and the\n"
        "exact commands.\n",
    ]
    trees = {script: ast.parse(script.read_text()) for script in sorted(STUDIES.glob("*.py"))}
    # the studies that draw a figure first
    order = sorted(trees, key=lambda script: not _figure_files(trees[script]))
    for script in order:
        tree = trees[script]
        doc = ast.get_docstring(tree) or ""
        title, _, body = doc.partition("\n")
        parts.append(f"## {title.strip()}\n\n`studies/{script.name}`\n")
        for name in _figure_files(tree):
            if (DOCS / "figures" / name).exists():
                parts.append(f"```{{image}} figures/{name}\n:width: 100%\n```\n")
        # the docstring is reStructuredText (its math, literal blocks and roles)
        parts.append(f"```{{eval-rst}}\n{body.strip()}\n```\n")
    return "\n".join(parts)


def _write(app: Any) -> None:
    text = gallery()
    if not PAGE.exists() or PAGE.read_text() != text:
        PAGE.write_text(text)


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _write)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
