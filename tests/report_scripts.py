"""Import a script under ``reports/`` (not a package) as a module, for the tests of the report tools."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

REPORTS = Path(__file__).resolve().parents[1] / "reports"


def load_report_script(relative: str) -> ModuleType:
    """The module of ``reports/RELATIVE`` (e.g. ``"performance/arithmetic.py"``), executed once per call."""
    path = REPORTS / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None, f"cannot import {path}"
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
