"""The gains cache (bench/control/gains_cache.py): what a run reads from it must be what a fresh
synthesis gives, a stale entry is never used, and a damaged or foreign file is ignored safely."""

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.control import compensator, design, gains_cache, lq
from bench.control.loader import controller_block, estimator_block, read_controller, synthesize

ROOT = Path(__file__).resolve().parents[2]
CONTROLLERS = sorted((ROOT / "controllers").glob("*.yaml"))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty gains cache of this test's own (the suite's shared one may be warm)."""
    root = tmp_path / "cache"
    monkeypatch.setenv("BENCH_CACHE_DIR", str(root))
    return root / "gains"


@pytest.fixture
def no_synthesis(monkeypatch):
    """Make every synthesis fail: only the cache can answer (python-control not importable)."""
    def refuse(*a, **k):
        raise AssertionError("synthesised although the cache holds the result")

    def arm():
        monkeypatch.setattr(design, "_care_gain", refuse)
        monkeypatch.setattr(design, "_discrete_kalman", refuse)
        monkeypatch.setattr(lq, "predictor", refuse)  # the delay predictor's ZOH model
        monkeypatch.setitem(sys.modules, "control", None)  # import control -> ImportError
    return arm


def run_arrays(path) -> dict:
    """Every number the blocks of a controller file run with, by name."""
    cfg, data = read_controller(path)
    dsg = synthesize(cfg, where_data=data)
    blk = controller_block("c", path, step_s=0.001)
    est = estimator_block("e", path, step_s=0.001)
    out = {"K": dsg.K, "poles": dsg.poles, "est_L": dsg.est_L, "est_poles": dsg.est_poles}
    for name in ("Kx", "Ki", "Phi", "Gam", "K", "M", "Ad", "Bd"):
        if hasattr(blk, name):
            out[f"block.{name}"] = getattr(blk, name)
    for part in ("Ci", "Co"):
        if hasattr(blk, part):
            for m in "ABCD":
                out[f"{part}.{m}"] = getattr(getattr(blk, part), m)
    if getattr(blk, "tilt_model", None) is not None:
        for i, m in enumerate(blk.tilt_model):
            out[f"tilt.{i}"] = m
    if est is not None:
        for name in ("Ad", "Bd", "M", "L_cont", "poles"):
            out[f"est.{name}"] = getattr(est, name)
    return {k: np.asarray(v) for k, v in out.items() if v is not None}


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("path", CONTROLLERS, ids=lambda p: p.stem)
def test_cached_gains_are_the_freshly_synthesised_ones(path, cache, no_synthesis):
    fresh = run_arrays(path)
    assert any(cache.glob("*.json")) or read_controller(path)[0].type == "pid"
    no_synthesis()
    assert same(run_arrays(path), fresh)  # bit for bit, and from the cache alone


def _copy(src: Path, dst: Path, old: str, new: str, extra: str = "") -> Path:
    text = src.read_text()
    assert old in text
    dst.write_text(text.replace(old, new, 1) + extra)
    return dst


def test_an_edited_controller_file_is_synthesised_again(tmp_path, cache):
    f = _copy(ROOT / "controllers" / "roll_lqg.yaml", tmp_path / "roll.yaml", "Q: [80,", "Q: [80,")
    before = run_arrays(f)
    _copy(f, f, "Q: [80,", "Q: [120,")
    after = run_arrays(f)
    assert not np.array_equal(after["K"], before["K"])
    fresh_dir = tmp_path / "fresh"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("BENCH_CACHE_DIR", str(fresh_dir))
        assert same(run_arrays(f), after)


def test_an_edited_compensator_is_discretised_again(tmp_path, cache):
    src = ROOT / "controllers" / "roll_leadlag.yaml"
    f = _copy(src, tmp_path / "roll.yaml", "rate_hz: 100", "rate_hz: 100")
    before = run_arrays(f)
    _copy(f, f, "rate_hz: 100", "rate_hz: 200")
    after = run_arrays(f)
    assert not np.array_equal(after["Ci.A"], before["Ci.A"])
    assert same(after, run_arrays_fresh(f, tmp_path / "fresh"))


def run_arrays_fresh(path, root) -> dict:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("BENCH_CACHE_DIR", str(root))
        return run_arrays(path)


def test_a_changed_vehicle_is_synthesised_again(tmp_path, cache):
    veh = _copy(ROOT / "fmus" / "quadrotor" / "params.yaml", tmp_path / "vehicle.yaml",
                "motor_cutoff_rad_s: 15.36", "motor_cutoff_rad_s: 15.36")
    f = _copy(ROOT / "controllers" / "roll_lqg.yaml", tmp_path / "roll.yaml", "name:", "name:",
              f"vehicle: {veh}\n")
    before = run_arrays(f)
    _copy(veh, veh, "motor_cutoff_rad_s: 15.36", "motor_cutoff_rad_s: 12.0")
    after = run_arrays(f)
    for k in ("K", "est_L", "est.M", "block.Phi"):
        assert not np.array_equal(after[k], before[k]), k
    assert same(after, run_arrays_fresh(f, tmp_path / "fresh"))


class _Boom:
    """Unpickling this writes a marker file: the proof that a cache file was unpickled."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "unpickled"))


def _damage(kind: str, entry: Path, marker: Path) -> None:
    good = json.loads(entry.read_text())
    if kind == "garbage":
        entry.write_bytes(b"\x00\xff not json at all")
    elif kind == "truncated":
        entry.write_text(entry.read_text()[: len(entry.read_text()) // 2])
    elif kind == "empty":
        entry.write_bytes(b"")
    elif kind == "pickle":
        entry.write_bytes(pickle.dumps(_Boom(marker)))
    elif kind == "npz":
        with entry.open("wb") as fh:
            np.savez(fh, a=np.array([_Boom(marker)], dtype=object))
    elif kind == "foreign key":
        entry.write_text(json.dumps({**good, "key": "0" * 64}))
    elif kind == "other format":
        entry.write_text(json.dumps({**good, "format": "someone-else/1"}))
    elif kind == "wrong shape":
        good["arrays"][0]["shape"] = [7, 7]
        entry.write_text(json.dumps(good))
    elif kind == "wrong values":
        good["arrays"][0]["real"] = ["1.0", None]
        entry.write_text(json.dumps(good))
    elif kind == "non-finite":
        good["arrays"][0]["real"][0] = float("nan")
        entry.write_text(json.dumps(good))
    elif kind == "a list":
        entry.write_text("[1, 2, 3]")
    elif kind == "huge":
        entry.write_bytes(b" " * (gains_cache.MAX_BYTES + 1))
    else:
        raise ValueError(kind)


KINDS = ["garbage", "truncated", "empty", "pickle", "npz", "foreign key", "other format",
         "wrong shape", "wrong values", "non-finite", "a list", "huge"]


@pytest.mark.parametrize("kind", KINDS)
def test_a_damaged_or_foreign_entry_is_ignored_and_rewritten(kind, tmp_path, cache):
    path = ROOT / "controllers" / "roll_lqg.yaml"
    fresh = run_arrays(path)
    marker = tmp_path / "marker"
    entries = sorted(cache.glob("*.json"))
    assert entries
    for entry in entries:
        _damage(kind, entry, marker)
    assert same(run_arrays(path), fresh)
    assert not marker.exists()
    for entry in entries:  # rewritten well-formed: the next run hits again
        assert json.loads(entry.read_text())["format"] == gains_cache.FORMAT


def test_an_unwritable_cache_only_costs_time(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("BENCH_CACHE_DIR", str(blocker))
    fresh = run_arrays(ROOT / "controllers" / "roll_lqg.yaml")
    assert blocker.read_text() == "not a folder"
    assert fresh["K"].shape == (1, 4)


def test_the_cache_lives_in_the_user_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("BENCH_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    run_arrays(ROOT / "controllers" / "roll_lqg.yaml")
    assert list((tmp_path / "xdg" / "bench" / "gains").glob("lqr-*.json"))
    package = Path(gains_cache.__file__).parents[1]
    assert not list(package.rglob("lqr-*.json"))


def test_keys_see_every_input_and_the_code(cache):
    calls = []

    def compute():
        calls.append(1)
        return (np.array([1.0, 2.0]),)

    a = np.array([[1.0, 2.0]])
    gains_cache.cached("t", (a, 0.01, "zoh"), compute)
    gains_cache.cached("t", (a.copy(), 0.01, "zoh"), compute)  # same content: a hit
    assert len(calls) == 1
    for inputs in [(a.T, 0.01, "zoh"), (a + 1e-15, 0.01, "zoh"), (a, 0.02, "zoh"), (a, 0.01, "tustin")]:
        gains_cache.cached("t", inputs, compute)
    gains_cache.cached("u", (a, 0.01, "zoh"), compute)
    assert len(calls) == 6
    assert gains_cache._key("t", (a,), __file__, ()) != gains_cache._key("t", (a,), design.__file__, ())


def test_complex_and_empty_arrays_round_trip(cache):
    out = (np.array([-1 + 2j, -1 - 2j]), np.zeros((0, 0)), np.array(-0.0))
    gains_cache.cached("rt", (1.0,), lambda: out)
    back = gains_cache.cached("rt", (1.0,), lambda: pytest.fail("not cached"))
    assert all(np.array_equal(x, y) and x.shape == y.shape for x, y in zip(out, back))
    assert np.signbit(back[2])


def test_warm_runs_import_no_python_control_scipy_signal_or_matplotlib(tmp_path, monkeypatch):
    """A run of an LQ case (synthesised by scipy) and of a compensator case designed before (its
    discretisation in the cache) import none of the analysis libraries."""
    monkeypatch.setenv("BENCH_CACHE_DIR", str(tmp_path / "cache"))
    run_arrays(ROOT / "controllers" / "roll_leadlag.yaml")  # the first run: python-control, here
    code = ("import sys; from bench.cases.runner import run_case; "
            + "".join(f"run_case({str(ROOT / 'testcases' / c)!r}, record=False); "
                      for c in ("roll_lqg.yaml", "roll_leadlag.yaml"))
            + "print(sorted(m for m in ('control', 'scipy.signal', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_a_warm_run_does_not_import_scipy_linalg(tmp_path, monkeypatch):
    """roll_lqg (LQG with delay prediction) with its gains and predictor in the cache: the run
    needs none of scipy.linalg's solvers, so it does not import them (0.06-0.1 s of start-up)."""
    monkeypatch.setenv("BENCH_CACHE_DIR", str(tmp_path / "cache"))
    case = str(ROOT / "testcases" / "roll_lqg.yaml")
    code = ("import sys; from bench.cases.runner import run_case; "
            f"r = run_case({case!r}, record=False); "
            "print(r.ok, 'scipy.linalg' in sys.modules)")
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           cwd=tmp_path, timeout=300) for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[-1].stderr
    cold, warm = (r.stdout.strip().splitlines()[-1] for r in runs)
    assert cold == "True True"  # the first run synthesised with scipy.linalg ...
    assert warm == "True False"  # ... the next one read everything back


def test_compensator_discretisation_is_python_controls(cache):
    import control

    spec = {"gain": 3.0, "zeros": [-2.0], "poles": [-20.0, 0.0]}
    for method in ("tustin", "zoh"):
        A, B, C, D = compensator.discretize(spec, 0.01, method)
        ref = control.c2d(control.ss(compensator.zpk_tf(spec)), 0.01, method=method)
        for mine, theirs in zip((A, B, C, D), (ref.A, ref.B, ref.C, ref.D)):
            assert np.array_equal(mine, theirs)


@pytest.mark.parametrize("name", ["position_lqg_square", "roll_lqg"])
def test_a_case_flies_the_same_with_a_cold_and_a_warm_cache(name, cache):
    """Same case, same metrics, whether its gains (and roll_lqg's delay predictor) were
    synthesised now or read back: a fresh array and a parsed one must also have the same memory
    layout (a transposed gain multiplies in another summation order: position_lqg_square
    differed in its 14th digit)."""
    from bench.cases.regression import run_suite

    case = [ROOT / "testcases" / f"{name}.yaml"]
    cold, = run_suite(case, workers=1, record=False)
    assert any(cache.glob("*.json"))
    warm, = run_suite(case, workers=1, record=False)
    assert cold.error is None and cold.metrics == warm.metrics
