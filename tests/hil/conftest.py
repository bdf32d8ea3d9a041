"""Every HIL test writes its logs (MCAP, rig JSON lines) into its own tmp_path."""

import pytest


@pytest.fixture(autouse=True)
def _logs_in_tmp_path(tmp_path, monkeypatch):
    monkeypatch.setenv("BENCH_LOG_DIR", str(tmp_path))
