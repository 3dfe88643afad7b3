"""``secmpc bench stills``: the docs' still frames come from one command."""

from __future__ import annotations

import json

import matplotlib.image
import numpy as np
import pytest

from secmpc_casadi.benchmarks import stills
from secmpc_casadi.cli import main


def test_the_frame_is_the_middle_of_its_phase():
    times = np.arange(10) * 0.03
    phases = np.array([1, 1, 2, 2, 2, 2, 3, 3, 3, 3])
    assert stills.pick_frame(times, phases, 2, 0.5) == 4
    assert stills.pick_frame(times, phases, None, 0.4) == 4
    with pytest.raises(RuntimeError, match="phase 5 never ran"):
        stills.pick_frame(times, phases, 5, 0.5)


def test_quick_stills_write_an_image(tmp_path):
    out = tmp_path / "images"
    document = tmp_path / "stills.json"
    assert main(["bench", "stills", "--quick", "--out", str(out), "--json", str(document)]) == 0
    image = matplotlib.image.imread(out / "pushing.png")
    assert image.ndim == 3 and image.shape[0] > 100 and image.std() > 0.01  # not blank
    assert json.loads(document.read_text())["stills"]["pushing.png"]["seed"] == 0
