"""Static import scan for the layering tests: every module a Python file imports, including imports inside
functions and ``__main__`` blocks (which an import-time check would not see)."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Iterator


def imported_modules(path: Path) -> Iterator[tuple[int, str]]:
    """(line, module) of each ``import X`` and ``from X import ...`` in ``path`` (``from . import`` gives '')."""
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield node.lineno, node.module or ""
