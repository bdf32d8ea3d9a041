"""bench.fmi is the only module that calls FMI: no FMU driver hides elsewhere in the package."""

from __future__ import annotations

import re
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench"

#: an FMU loaded or stepped outside bench.fmi: fmpy's FMU classes, its simulate/extract helpers,
#: or a raw FMI C function
DRIVER = re.compile(r"fmpy\.fmi[123]\b|FMU[23](Slave|Model)|instantiate_fmu|simulate_fmu|"
                    r"fmpy\s+import\s+[^\n]*\b(extract|simulate_fmu|instantiate_fmu)\b|"
                    r"\bfmi[23](DoStep|Get[A-Z]|Set[A-Z]|Instantiate|EnterInit|ExitInit|Terminate\b|"
                    r"FreeInstance|Reset)")


def test_no_module_outside_bench_fmi_drives_an_fmu():
    offenders = []
    for path in sorted(BENCH.rglob("*.py")):
        if path.is_relative_to(BENCH / "fmi"):
            continue
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            if DRIVER.search(line):
                offenders.append(f"{path.relative_to(BENCH.parent)}:{n}: {line.strip()}")
    assert offenders == []


def test_the_fmu_block_has_no_fmi_version_branch():
    source = (BENCH / "blocks" / "fmu.py").read_text()
    assert not re.search(r"version\s*[=!]=|fmi_version|fmi2|fmi3", source)
