"""Shared fixtures: one compiled-solver cache per test session unless the caller set one."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

# Tests import `tests.problems`, `benchmarks`, `sims` and `problems` from the checkout.
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

# Offscreen rendering without a display (EGL), set before any test imports mujoco.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

if "SECMPC_CACHE_DIR" not in os.environ:
    os.environ["SECMPC_CACHE_DIR"] = tempfile.mkdtemp(prefix="secmpc-test-cache-")
