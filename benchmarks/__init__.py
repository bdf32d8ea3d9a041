"""Performance harness: ``python -m benchmarks [--quick]`` (see ``benchmarks/__main__.py``).

Each area's script (``fmu_stepping.py``, ``closed_loop.py``, ``recording.py``, ``regress.py``,
``sweep.py``, ``diagnose.py``, ``hil_timing.py``, ``master_overhead.py``) also runs alone.  Scripts
print figures; nothing here asserts a timing.
"""
