"""Local workers (``bench regress --workers N``): forked from a fork server that has imported what
a case needs, with this process's environment, the items started in the order asked for."""

import importlib.util
import multiprocessing
import os
import sys

import pytest

from bench.cases import regression as rg

pytestmark = pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(),
                                reason="no fork server on this platform (workers are spawned)")


def _worker_state(name: str) -> dict:
    """What a worker has when its first item arrives."""
    return {"name": name, "runner_imported": "bench.cases.runner" in sys.modules,
            "probe": os.environ.get("BENCH_TEST_PROBE"), "start": multiprocessing.get_start_method()}


def test_every_preloaded_module_exists():
    # the fork server skips a module it cannot import without a word: a renamed module would
    # silently bring the workers' import cost back
    assert all(importlib.util.find_spec(m) is not None for m in rg.WORKER_PRELOAD)


def test_workers_start_with_bench_imported_and_this_process_environment(monkeypatch):
    rg.start_local_workers()  # the server starts (as bench regress does) before the variable is set
    monkeypatch.setenv("BENCH_TEST_PROBE", "set after the fork server started")
    out = rg.parallel_map(_worker_state, [("a",), ("b",), ("c",)], workers=2, order=[2, 0, 1])
    assert [o["name"] for o in out] == ["a", "b", "c"]  # input order, whatever the start order
    assert all(o["start"] == "forkserver" and o["runner_imported"] for o in out)
    assert all(o["probe"] == "set after the fork server started" for o in out)


def test_cases_start_longest_simulated_first(tmp_path, monkeypatch):
    for name, duration in [("short", "2.0"), ("long", "30.0"), ("broken", "[not, a, number]")]:
        (tmp_path / f"{name}.yaml").write_text(f"duration_s: {duration}\n")
    (tmp_path / "unreadable.yaml").write_text("duration_s: [\n")
    paths = [tmp_path / f"{n}.yaml" for n in ("short", "broken", "long", "unreadable")]
    assert [rg.simulated_s(p) for p in paths] == [2.0, 0.0, 30.0, 0.0]
    seen = {}
    monkeypatch.setattr(rg, "parallel_map", lambda func, items, **kw: seen.update(kw) or [])
    rg.run_suite(paths, workers=2, record=False)
    assert seen["order"] == [2, 0, 1, 3]  # longest first; unreadable ones last, in input order
