"""Fixtures: a recorded closed loop (tests/recording/recording_blocks.py) with events and a verdict."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "recording"))


@pytest.fixture(scope="session")
def loop_log(tmp_path_factory):
    """Path of a 3 s recording of the test loop (seed 1)."""
    from recording_blocks import record_loop

    path = tmp_path_factory.mktemp("rec") / "loop.mcap"
    record_loop(path)
    return path
