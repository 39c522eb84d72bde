"""Build step of the wheel: ship the data folders inside the package.

The repository's top-level ``aircraft/`` and ``curriculum/`` folders are the only source of
truth (they are edited there and read there from a checkout). A wheel has no checkout
beside it, so ``build_py`` copies their TOML files to ``harness/data/<kind>/`` in the build
tree, where :func:`harness.config.data_dir` finds them after a non-editable
``pip install .`` (``tests/test_install.py`` builds, installs and runs such a wheel).
Everything else about the package is declared in ``pyproject.toml``.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

#: Top-level data folders copied into the package as ``harness/data/<name>``.
DATA_FOLDERS = ("aircraft", "curriculum")
ROOT = Path(__file__).resolve().parent


class BuildPyWithData(build_py):
    """``build_py`` plus the data folders (not in editable installs: they read the checkout)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for name in DATA_FOLDERS:
            dest = Path(self.build_lib) / "harness" / "data" / name
            dest.mkdir(parents=True, exist_ok=True)
            for src in sorted((ROOT / name).glob("*.toml")):
                self.copy_file(str(src), str(dest / src.name))


setup(cmdclass={"build_py": BuildPyWithData})
