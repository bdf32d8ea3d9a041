"""Regression: the FMI 2 logger outlives every FMU block (fmpy's native proxy keeps one global one).

Before the fix, a block's own logger was registered with ``fmpy.logging.addLoggerProxy``; once the
block was garbage-collected, the next FMI 2 FMU that logged (here fmpy's own ``simulate_fmu``)
called freed memory and the process died with SIGSEGV (rc 139).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent("""
    import gc
    import fmpy
    from bench.blocks.fmu import FMUBlock
    from bench.blocks.fmu_build import ensure_fmu

    path = ensure_fmu("fmus/quadrotor.fmu")
    block = FMUBlock("plant", path)
    block.bind(1e-3)
    block.initialize(0.0)
    block.terminate()
    del block
    gc.collect()
    try:
        fmpy.simulate_fmu(str(path), stop_time=0.01, start_values={"mass_kg": -1})
    except Exception as exc:
        print("refused:", exc)
    # a second block still receives its own FMU's messages
    bad = FMUBlock("bad", path, start={"mass_kg": -1.0})
    bad.bind(1e-3)
    try:
        bad.initialize(0.0)
    except Exception as exc:
        print("block error:", exc)
    finally:
        bad.terminate()
""")


def test_fmpy_after_a_freed_block_logs_instead_of_crashing():
    proc = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    out = proc.stdout + proc.stderr
    # fmpy's run failed cleanly and its FMU's message was printed (fmpy's default printer)
    assert "refused:" in proc.stdout
    assert "invalid parameters: mass_kg must be > 0" in out.split("block error:")[0]
    # the block's error carries its own FMU's message, routed through the shared logger
    block_line = proc.stdout.split("block error:")[1]
    assert "invalid parameters: mass_kg must be > 0" in block_line
