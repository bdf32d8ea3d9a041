"""``bench sim`` runs an SSP file: FMU components, their connections and parameter bindings.

The SSP is built here from the project's lag FMU (two instances in a chain, parameters bound on
the components and on the system) and must give the same CSV as the same system written as a
bench system file; a hostile SSP is one line, exit 2.
"""

from __future__ import annotations

import csv
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bench.blocks.fmu_build import ensure_fmu
from bench.cli import main

FMUS = Path(__file__).resolve().parents[2] / "fmus"


def parameter_set(name, values):
    rows = "".join(f'<ssv:Parameter name="{k}"><ssv:Real value="{v}"/></ssv:Parameter>'
                   for k, v in values.items())
    return (f'<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="{name}"><ssv:Parameters>{rows}</ssv:Parameters>'
            f'</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>')


def component(name, source, params):
    return (f'<ssd:Component name="{name}" type="application/x-fmu-sharedlibrary" source="{source}">'
            '<ssd:Connectors><ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>'
            '<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>'
            f'{parameter_set(name, params)}</ssd:Component>')


def ssd(source="resources/lag.fmu", doctype="") -> str:
    return (f'<?xml version="1.0" encoding="UTF-8"?>{doctype}'
            '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
            'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
            'version="1.0" name="chain">'
            '<ssd:System name="chain" description="two lags in a chain">'
            '<ssd:Connectors><ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>'
            '</ssd:Connectors>'
            f'{parameter_set("system", {"second.K": 2.0})}'
            '<ssd:Elements>'
            f'{component("first", source, {"u": 1.0, "T": 0.05})}'
            f'{component("second", "resources/lag.fmu", {"T": 0.2})}'
            '</ssd:Elements><ssd:Connections>'
            '<ssd:Connection startElement="first" startConnector="y" endElement="second" endConnector="u"/>'
            '<ssd:Connection startElement="second" startConnector="y" endConnector="out"/>'
            '</ssd:Connections>'
            '<ssd:SystemGeometry x1="0" y1="0" x2="1" y2="1"/>'
            '</ssd:System><ssd:DefaultExperiment startTime="0" stopTime="0.4"/>'
            '</ssd:SystemStructureDescription>')


def make_ssp(path: Path, text: str, fmu: Path) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        zf.write(fmu, "resources/lag.fmu")
    return path


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.fixture(scope="module")
def lag():
    return ensure_fmu(FMUS / "lag.fmu")


def test_ssp_runs_like_the_same_system_file(tmp_path, lag, capsys):
    ssp = make_ssp(tmp_path / "chain.ssp", ssd(), lag)
    assert main(["sim", str(ssp), "-o", str(tmp_path / "ssp.csv"), "--step-size", "0.001"]) == 0
    system = tmp_path / "chain.yaml"
    system.write_text(f"step_s: 0.001\nstop_time_s: 0.4\nblocks:\n"
                      f"  first: {{kind: fmu, params: {{path: '{lag}', start: {{u: 1.0, T: 0.05}}}}}}\n"
                      f"  second: {{kind: fmu, params: {{path: '{lag}', start: {{T: 0.2, K: 2.0}}}}}}\n"
                      "connections:\n  - [first.y, second.u]\n")
    assert main(["sim", str(system), "-o", str(tmp_path / "yaml.csv")]) == 0
    head, got = read(tmp_path / "ssp.csv")
    assert head == ["time", "first.y", "second.y"]
    assert (tmp_path / "ssp.csv").read_text() == (tmp_path / "yaml.csv").read_text()
    t, y1, y2 = got.T
    assert t[-1] == pytest.approx(0.4)  # the SSD's default experiment
    np.testing.assert_allclose(y1, 1 - np.exp(-t / 0.05), atol=1e-9)  # bindings applied
    # second = 2 / (0.2 s + 1) driven by first (delayed by one step: no feedthrough)
    assert y2[-1] == pytest.approx(2 * (1 - (0.2 * np.exp(-0.4 / 0.2) - 0.05 * np.exp(-0.4 / 0.05))
                                        / (0.2 - 0.05)), abs=2e-3)


def test_ssp_without_a_step_needs_step_size(tmp_path, lag, capsys):
    ssp = make_ssp(tmp_path / "chain.ssp", ssd(), lag)
    assert main(["sim", str(ssp), "-o", str(tmp_path / "o.csv")]) == 2
    assert "no step size" in capsys.readouterr().err


@pytest.mark.parametrize("text, pattern", [
    (ssd(source="../../lag.fmu"), r"source '\.\./\.\./lag\.fmu' is not a file inside the archive"),
    (ssd(doctype='<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'), r"DOCTYPE"),
    (ssd().replace('version="1.0" name="chain"', 'name="chain"', 1), r"invalid SystemStructure\.ssd"),
    (ssd().replace('endElement="second" endConnector="u"', 'endElement="second" endConnector="uu"'),
     r"uu"),
])
def test_bad_ssp_files_are_one_line_errors(tmp_path, lag, capsys, text, pattern):
    import re

    ssp = make_ssp(tmp_path / "bad.ssp", text, lag)
    assert main(["sim", str(ssp), "-o", str(tmp_path / "o.csv"), "--step-size", "0.01"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) <= 3 and "Traceback" not in err  # validation lists problems
    assert re.search(pattern, err), err
