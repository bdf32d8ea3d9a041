"""The fuzz suite's process runner and seed case, for the trust tests (one import path)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fuzz"))

from fuzz_harness import assert_clean_error, run_bench  # noqa: E402
from fuzz_inputs import ROOT, base_case, write_yaml  # noqa: E402

__all__ = ["ROOT", "assert_clean_error", "base_case", "run_bench", "write_yaml"]
