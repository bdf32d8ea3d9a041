"""The fuzz suite's process runner and seed case and the Dask cluster helper, for the trust tests."""

import sys
from pathlib import Path

for folder in ("fuzz", "cases"):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / folder))

from cluster_support import dask_cluster_at  # noqa: E402
from fuzz_harness import assert_clean_error, run_bench  # noqa: E402
from fuzz_inputs import ROOT, base_case, write_yaml  # noqa: E402

__all__ = ["ROOT", "assert_clean_error", "base_case", "dask_cluster_at", "run_bench", "write_yaml"]
