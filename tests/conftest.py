"""Shared pytest setup: headless matplotlib, quiet numba."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
