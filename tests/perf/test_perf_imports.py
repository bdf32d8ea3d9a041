"""Start-up (issue 18): a command imports what its work needs, and no more.

Each check runs the command in a fresh process and looks at its ``sys.modules``, so that a
module-level import added back on the path (a second of start-up) fails here, not in a benchmark.
"""

import json
import subprocess
import sys

from bench.plants import dsp
from bench.plants.cards import ModelCard, write_card
from benchmarks.truthsim import TruthSpec, simulate, write_csv

#: what a linear card's diagnosis does not need: the FMI layer and FMPy (fmu/python cards are
#: linearised through them), the plotting and control-design libraries, scipy.optimize (its
#: solvers are bench.diagnose.solvers) and what it would pull in
NOT_FOR_A_LINEAR_DIAGNOSIS = ("fmpy", "bench.fmi", "bench.plants.linearize",
                              "bench.plants.card_linearize", "matplotlib", "control",
                              "scipy.optimize", "scipy.sparse", "scipy.spatial")


def _modules_after(argv: list[str], cwd) -> tuple[int, list[str], str]:
    code = ("import contextlib, io, json, sys\n"
            "from bench.cli import main\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n"
            f"    rc = main({argv!r})\n"
            "print(json.dumps([rc, sorted(sys.modules), out.getvalue()]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    return tuple(json.loads(proc.stdout.strip().splitlines()[-1]))


def test_a_single_axis_diagnosis_imports_no_fmi_layer_plotting_or_design(tmp_path):
    card = ModelCard(kind="transfer_function", name="roll_axis", input="u", output="roll",
                     num=[2687.0], den=[1.0, 15.36, 0.0, 0.0])
    write_card(card, tmp_path / "card.yaml")
    spec = TruthSpec(name="record_1s", category="delay", seed=3, effects={"input_delay": 0.02},
                     duration_s=1.0)
    data = write_csv(tmp_path / "record.csv", simulate(spec))
    rc, modules, out = _modules_after(["diagnose", "--model", str(tmp_path / "card.yaml"), "--data",
                                       str(data), "--json", "--window-s", "0.4"], tmp_path)
    assert rc == 0 and json.loads(out)["model"]["kind"] == "transfer_function"
    assert "bench.diagnose.core" in modules  # the diagnosis ran in this process
    assert [m for m in NOT_FOR_A_LINEAR_DIAGNOSIS if m in modules] == []
    if dsp._kernel() is not None:  # with a C compiler, scipy.signal's 0.5 s import is not paid
        assert [m for m in ("scipy.signal", "scipy.stats") if m in modules] == []
