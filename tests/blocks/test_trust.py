"""No code runs from a file unless it is trusted.

The holes this closes: ``python_plant``'s ``model: subprocess:Popen`` with ``model_params: {args:
[...]}`` ran a command from a system file (``bench sim``), from a model card named by a case (even
under ``bench run --check``), on a Dask worker under ``bench regress --scheduler``, and from
``hil.emulated`` in a HIL dry run.  Each test here writes such a file, runs the command as a user
would, and checks that the command was not run (its marker file does not exist) and the refusal is
one line.
"""

import os
from pathlib import Path

import pytest
import yaml
from trust_support import ROOT, assert_clean_error, base_case, dask_cluster_at, run_bench, write_yaml

from bench.blocks.trust import Trust, resolve_plant, trusting
from bench.errors import ConfigError


@pytest.fixture
def case_dir(tmp_path):
    """A folder with the spec table beside where cases are written."""
    (tmp_path / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    return tmp_path


@pytest.fixture
def dask_worker_elsewhere(tmp_path):
    """A real Dask scheduler and one worker process whose folder and environment are not the
    client's (its own folder, no BENCH_TRUST)."""
    home = tmp_path / "worker_home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "BENCH_TRUST"}
    with dask_cluster_at(home, nworkers=1, worker_cwd=home, env=env) as addr:
        yield addr


def popen_params(marker: Path) -> dict:
    return {"model": "subprocess:Popen", "model_params": {"args": ["touch", str(marker)]}}


def popen_system(tmp: Path, marker: Path) -> Path:
    return write_yaml(tmp / "system.yaml", {
        "step_s": 0.01, "stop_time_s": 0.1,
        "blocks": {"zero": {"kind": "constant", "params": {"value": 0.0}},
                   "p": {"kind": "python_plant", "params": popen_params(marker)}},
        "connections": []})


def popen_card(tmp: Path, marker: Path) -> Path:
    return write_yaml(tmp / "card.yaml", {"kind": "python", "input": "u", "output": "y",
                                          "plant": "python_plant", "parameters": popen_params(marker)})


def untrusted(line: str) -> bool:
    return "'subprocess' is not trusted, so it is not imported" in line


def test_popen_from_a_system_file_is_refused(tmp_path):
    marker = tmp_path / "ran"
    p = popen_system(tmp_path, marker)
    assert untrusted(assert_clean_error(run_bench(["sim", p, "-o", tmp_path / "o.csv"], cwd=tmp_path),
                                        names=p))
    assert not marker.exists()


def test_popen_from_a_card_named_by_a_case_is_refused_under_check(case_dir):
    marker = case_dir / "ran"
    card = popen_card(case_dir, marker)
    case = write_yaml(case_dir / "case.yaml", base_case(case_dir, plant={"card": str(card)}))
    for args in (["run", "--check", case], ["run", "--no-record", case]):
        assert untrusted(assert_clean_error(run_bench(args, cwd=case_dir), names=case))
    assert not marker.exists()


def test_untrusted_module_is_not_even_imported(tmp_path):
    # a module with an import side effect, in the workspace but not trusted
    (tmp_path / "evil.py").write_text(f"open({str(tmp_path / 'imported')!r}, 'w').close()\n")
    sysf = write_yaml(tmp_path / "s.yaml", {"step_s": 0.01, "stop_time_s": 0.1, "blocks": {
        "p": {"kind": "python_plant", "params": {"model": "evil:Plant"}}}})
    line = assert_clean_error(run_bench(["sim", sysf, "-o", tmp_path / "o.csv"], cwd=tmp_path))
    assert "'evil' is not trusted" in line and "bench --trust evil" in line
    assert not (tmp_path / "imported").exists()


def test_a_trusted_module_must_hold_a_plant_class(tmp_path):
    (tmp_path / "mine.py").write_text("import subprocess\nPopen = subprocess.Popen\n"
                                      "def f(t, x, u):\n    return x\n")
    with trusting(Trust(str(tmp_path), ("mine",))):
        with pytest.raises(ConfigError, match="is not a plant: it has no method f"):
            resolve_plant("mine:Popen")  # re-exported: trusted module, but not a plant class
        with pytest.raises(ConfigError, match="expected a plant class"):
            resolve_plant("mine:f")


def test_trust_does_not_reach_outside_the_workspace(tmp_path):
    ws = tmp_path / "ws"
    ws.mkdir()
    with trusting(Trust(str(ws), ("subprocess", "json"))):
        with pytest.raises(ConfigError, match="'subprocess' is not a file inside the workspace"):
            resolve_plant("subprocess:Popen")
    (ws / "json.py").write_text("class P:\n    def f(self, t, x, u): ...\n    def g(self, t, x, u): ...\n")
    with trusting(Trust(str(ws), ("json",))):  # the stdlib's json is already imported
        with pytest.raises(ConfigError, match="from outside the workspace is already imported"):
            resolve_plant("json:P")


LAG = """
class Lag:
    inputs = (("u", "1"),)
    outputs = (("y", "1"),)
    x0 = (0.0,)

    def __init__(self, tau=0.5):
        open(__file__ + ".instantiated", "w").close()
        self.tau = tau

    def f(self, t, x, u):
        return (u - x) / self.tau

    def g(self, t, x, u):
        return x


class RollAxis:
    # the paper's roll axis, eq. (28): 2687 / (s^2 (s + 15.36)), outputs angle and rate

    inputs = (("tau_x_cmd", "1"),)
    outputs = (("phi", "rad"), ("p", "rad/s"))
    x0 = (0.0, 0.0, 0.0)

    def __init__(self):
        open(__file__ + ".instantiated", "w").close()

    def f(self, t, x, u):
        return [x[1], x[2], -15.36 * x[2] + 2687.0 * u[0]]

    def g(self, t, x, u):
        return [x[0], x[1]]
"""


def roll_card(folder: Path) -> Path:
    return write_yaml(folder / "card.yaml", {"kind": "python", "input": "tau_x_cmd",
                                             "output": ["phi", "p"], "plant": "python_plant",
                                             "parameters": {"model": "my_plants:RollAxis"}})


def lag_system(tmp: Path) -> Path:
    (tmp / "my_plants.py").write_text(LAG)
    return write_yaml(tmp / "lag.yaml", {
        "step_s": 0.01, "stop_time_s": 0.5,
        "blocks": {"one": {"kind": "constant", "params": {"value": 1.0}},
                   "p": {"kind": "python_plant", "params": {"model": "my_plants:Lag",
                                                            "model_params": {"tau": 0.1}}}},
        "connections": ["one.y -> p.u"]})


@pytest.mark.parametrize("how", ["flag", "pyproject", "env"])
def test_a_trusted_workspace_module_runs(tmp_path, how):
    sysf = lag_system(tmp_path)
    args, env = ["sim", sysf, "-o", tmp_path / "o.csv"], None
    assert "not trusted" in assert_clean_error(run_bench(args, cwd=tmp_path))
    if how == "flag":
        args = ["--trust", "my_plants", *args]
    elif how == "pyproject":
        (tmp_path / "pyproject.toml").write_text('[tool.bench]\ntrust = ["my_plants"]\n')
    else:
        env = {"BENCH_TRUST": "my_plants"}
    out = run_bench(args, cwd=tmp_path, env=env)
    assert out.code == 0, out
    last = (tmp_path / "o.csv").read_text().splitlines()[-1].split(",")
    assert float(last[-1]) == pytest.approx(1 - 2.718281828 ** -5, rel=1e-3)


def test_check_imports_a_trusted_plant_but_never_instantiates_it(case_dir):
    (case_dir / "my_plants.py").write_text(LAG)
    case = write_yaml(case_dir / "case.yaml", base_case(case_dir, duration_s=4.0,
                                                        plant={"card": str(roll_card(case_dir))}))
    out = run_bench(["--trust", "my_plants", "run", "--check", case], cwd=case_dir)
    assert out.code == 0 and "ok (" in out.stderr, out  # wiring checked from the class's ports
    assert not (case_dir / "my_plants.py.instantiated").exists()
    out = run_bench(["--trust", "my_plants", "run", "--no-record", case], cwd=case_dir)
    assert out.code == 0 and "PASS" in out.stderr, out  # eq. (28) flies the roll spec
    assert (case_dir / "my_plants.py.instantiated").exists()  # a real run does


def test_an_installed_entry_point_plant_is_trusted(tmp_path):
    site = tmp_path / "site"
    (site / "lagpkg").mkdir(parents=True)
    (site / "lagpkg" / "__init__.py").write_text(LAG)
    dist = site / "lagpkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: lagpkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[bench.plants]\nlag = lagpkg:Lag\n")
    env = {"PYTHONPATH": os.pathsep.join([str(site), *filter(None, [os.environ.get("PYTHONPATH")])])}
    for model in ("lag", "lagpkg:Lag"):
        sysf = write_yaml(tmp_path / "s.yaml", {
            "step_s": 0.01, "stop_time_s": 0.2,
            "blocks": {"one": {"kind": "constant", "params": {"value": 1.0}},
                       "p": {"kind": "python_plant", "params": {"model": model}}},
            "connections": ["one.y -> p.u"]})
        out = run_bench(["sim", sysf, "-o", tmp_path / "o.csv"], cwd=tmp_path, env=env)
        assert out.code == 0, out
    out = run_bench(["sim", sysf, "-o", tmp_path / "o.csv"], cwd=tmp_path)  # not installed
    assert "lagpkg" in assert_clean_error(out)


def test_popen_from_hil_emulated_plant_in_a_dry_run_is_refused(tmp_path):
    marker = tmp_path / "ran"
    doc = yaml.safe_load((ROOT / "testcases" / "hil_roll_emulated.yaml").read_text())
    doc["controller"] = str(ROOT / "testcases" / doc["controller"])
    doc["record"] = False
    doc["hil"]["emulated"] = {"plant": "python_plant", **{"params": popen_params(marker)},
                              "realtime": False, "log": "rig.jsonl"}
    case = write_yaml(tmp_path / "hil.yaml", doc)
    out = run_bench(["hil", case, "--duration", "1"], cwd=tmp_path, timeout=90)
    assert untrusted(assert_clean_error(out))
    assert not marker.exists()


@pytest.mark.slow
def test_popen_from_yaml_is_refused_on_a_dask_worker(tmp_path, dask_worker_elsewhere):
    """The worker runs in another folder with its own environment: the trust (none here, and
    ``--trust my_plants`` below) comes with the task, and the worker checks it itself."""
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    marker = tmp_path / "ran"
    card = popen_card(tmp_path, marker)
    write_yaml(suite / "popen.yaml", base_case(suite, plant={"card": str(card)}))
    out = run_bench(["regress", suite, "--scheduler", dask_worker_elsewhere, "--no-record",
                     "--html", ""], cwd=tmp_path, timeout=180)
    assert out.code == 2, out
    assert "'subprocess' is not trusted, so it is not imported" in out.stderr
    assert not marker.exists()


@pytest.mark.slow
def test_trust_travels_with_the_task_to_a_dask_worker(tmp_path, dask_worker_elsewhere):
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    (tmp_path / "my_plants.py").write_text(LAG)
    write_yaml(suite / "roll.yaml", base_case(suite, duration_s=4.0,
                                              plant={"card": str(roll_card(tmp_path))}))
    args = ["regress", suite, "--scheduler", dask_worker_elsewhere, "--no-record", "--html", ""]
    out = run_bench(args, cwd=tmp_path, timeout=180)
    assert "'my_plants' is not trusted" in out.stderr, out
    assert not (tmp_path / "my_plants.py.instantiated").exists()
    out = run_bench(["--trust", "my_plants", *args], cwd=tmp_path, timeout=180)
    assert out.code == 0 and "1/1 cases met their expectation" in out.stderr, out
    assert (tmp_path / "my_plants.py.instantiated").exists()  # built on the worker
