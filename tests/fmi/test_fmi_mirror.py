"""bench.fmi's instances held against fmpy's own FMU2Slave / FMU3Slave on the same FMUs.

Each FMU is extracted twice (bench.fmi and fmpy.extract) and run side by side with the same
start values and inputs: every output of every type must be identical after every step, states
must round-trip (get/set and serialise) the same way, termination and errors must be reported
alike.  The project's own FMUs always run; the Modelica Reference FMUs run when
``BENCH_REFERENCE_FMUS`` names a Reference-FMUs tree built with cmake into ``build2`` / ``build3``
(see benchmarks/reference_fmus.py; CI cannot fetch them).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import fmpy
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from bench.blocks.fmu_build import ensure_fmu
from bench.errors import FMUError
from bench.fmi import FMICallError, apply_start, instantiate, open_fmu

FMUS = Path(__file__).resolve().parents[2] / "fmus"
SUFFIX = {2: ".fmu", 3: ".fmi3.fmu"}
REF = os.environ.get("BENCH_REFERENCE_FMUS")
REFERENCE_MODELS = ("BouncingBall", "Dahlquist", "Feedthrough", "Stair", "VanDerPol")

# (fmu name, start values, step, steps)
OWN = [("lag", {"u": 0.7, "T": 0.05}, 1e-3, 300), ("feedthrough", {"gain": 3.0}, 1e-2, 50),
       ("quadrotor", {"phi0": 0.1, "p0": 0.5}, 1e-3, 300), ("stop_at", {"stop_time": 0.25}, 1e-2, 40),
       ("nan_after", {}, 1e-2, 20)]


def own_cases():
    return [pytest.param(name, v, start, h, n, id=f"{name}-fmi{v}")
            for name, start, h, n in OWN for v in (2, 3)]


def reference_cases():
    marks = pytest.mark.skipif(not REF, reason="BENCH_REFERENCE_FMUS not set (Reference FMUs are "
                                                "built locally; CI cannot fetch them)")
    return [pytest.param(m, v, id=f"{m}-fmi{v}", marks=marks) for m in REFERENCE_MODELS for v in (2, 3)]


def fmpy_getter(slave, version, kind):
    if kind == "Enumeration":
        kind = "Integer" if version == 2 else "Int64"
    return getattr(slave, "get" + kind)


def normalise(kind, value):
    if kind == "Boolean":
        return bool(value)
    if kind == "String" and isinstance(value, bytes):
        return value.decode()
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


class Pair:
    """The same FMU as a bench.fmi instance and as fmpy's slave."""

    def __init__(self, path: Path, tmp_path: Path, start: dict):
        self.archive = open_fmu(path)
        self.version = self.archive.fmi_version
        md = self.archive.md
        self.md = md
        self.ours = instantiate(self.archive, "ours")
        unzip = fmpy.extract(str(path), str(tmp_path / "fmpy"))
        cls = FMU2Slave if self.version == 2 else FMU3Slave
        self.theirs = cls(guid=md.guid, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="theirs")
        self.theirs.instantiate()
        apply_start(self.ours, start)
        from fmpy.simulation import apply_start_values

        apply_start_values(self.theirs, md, dict(start))
        scalar = [v for v in md.modelVariables if not v.shape and getattr(v, "alias", None) is None
                  and v.type != "Clock"]
        self.outputs = [v for v in scalar if v.causality == "output"]
        self.inputs = [v for v in scalar if v.causality == "input"]

    def initialise(self, t0=0.0):
        self.ours.enter_initialization_mode(start_time=t0)
        if self.version == 2:
            self.theirs.setupExperiment(startTime=t0)
            self.theirs.enterInitializationMode()
        else:
            self.theirs.enterInitializationMode(startTime=t0)
        self.ours.exit_initialization_mode()
        self.theirs.exitInitializationMode()

    def outputs_now(self):
        ours = [normalise(v.type, self.ours.get([v.valueReference], v.type)[0]) for v in self.outputs]
        theirs = [normalise(v.type, fmpy_getter(self.theirs, self.version, v.type)([v.valueReference])[0])
                  for v in self.outputs]
        return ours, theirs

    def set_inputs(self, k):
        for i, v in enumerate(self.inputs):
            if v.type in ("String", "Binary"):
                value = f"k{k}" if v.type == "String" else bytes([k % 256, i])
            elif v.type == "Boolean":
                value = (k + i) % 2 == 0
            elif v.type == "Enumeration":
                value = 1 + (k + i) % 2  # Feedthrough's enumeration has the items 1 and 2
            elif v.type in ("Real", "Float64", "Float32"):
                value = math.sin(0.1 * k + i)
            else:
                value = (k + i) % 7
            self.ours.set([v.valueReference], [value], v.type)
            kind = v.type if v.type != "Enumeration" else ("Integer" if self.version == 2 else "Int64")
            getattr(self.theirs, "set" + kind)([v.valueReference], [value])

    def close(self):
        with self.ours:
            pass
        try:
            self.theirs.terminate()
        except Exception:  # noqa: BLE001 - fmpy refuses terminate after a failure
            pass
        self.theirs.freeInstance()
        self.archive.close()


def run_side_by_side(path, tmp_path, start, h, n):
    pair = Pair(path, tmp_path, start)
    try:
        pair.initialise()
        ours, theirs = pair.outputs_now()
        assert ours == theirs
        for k in range(n):
            pair.set_inputs(k)
            outcome = pair.ours.do_step(k * h, h)
            if pair.version == 2:
                try:
                    pair.theirs.doStep(k * h, h)
                    their_stop = False
                except fmpy.fmi1.FMICallException as exc:
                    assert exc.status == 2  # Discard: the FMU stopped
                    their_stop = True
            else:
                _, their_stop, _, last = pair.theirs.doStep(k * h, h)
                assert outcome.last_successful_time == last
            assert (not outcome.completed) == their_stop, k
            if their_stop:
                assert outcome.terminate and "terminat" in outcome.reason
                return k
            ours, theirs = pair.outputs_now()
            assert ours == theirs, (k, [v.name for v in pair.outputs])
        return n
    finally:
        pair.close()


@pytest.mark.parametrize("name, version, start, h, n", own_cases())
def test_own_fmus_step_like_fmpy(tmp_path, name, version, start, h, n):
    steps = run_side_by_side(ensure_fmu(FMUS / f"{name}{SUFFIX[version]}"), tmp_path, start, h, n)
    if name == "stop_at":
        assert steps == 24  # the step from 0.24 to 0.25 asks to terminate
    else:
        assert steps == n


@pytest.mark.parametrize("model, version", reference_cases())
def test_reference_fmus_step_like_fmpy(tmp_path, model, version):
    path = Path(REF) / f"build{version}" / "fmus" / f"{model}.fmu"
    archive = open_fmu(path)
    de = archive.md.defaultExperiment
    archive.close()
    h = float(de.stepSize) if de and de.stepSize else 0.01
    stop = float(de.stopTime) if de and de.stopTime else 1.0
    run_side_by_side(path, tmp_path, {}, h, int(round(stop / h)))


@pytest.mark.parametrize("version", [2, 3])
def test_states_round_trip_like_fmpy(tmp_path, version):
    pair = Pair(ensure_fmu(FMUS / f"quadrotor{SUFFIX[version]}"), tmp_path, {"phi0": 0.2, "q0": -0.3})
    h = 1e-3
    try:
        pair.initialise()
        for k in range(50):
            pair.ours.do_step(k * h, h)
            pair.theirs.doStep(k * h, h)
        ours_state, their_state = pair.ours.get_state(), pair.theirs.getFMUState()
        blob = pair.ours.serialize_state(ours_state)
        assert blob == pair.theirs.serializeFMUState(their_state)
        for k in range(50, 80):
            pair.ours.do_step(k * h, h)
            pair.theirs.doStep(k * h, h)
        after = pair.outputs_now()
        pair.ours.set_state(ours_state)
        pair.theirs.setFMUState(their_state)
        assert pair.outputs_now()[0] == pair.outputs_now()[1]
        restored = pair.ours.deserialize_state(blob)
        for k in range(50, 80):
            pair.ours.do_step(k * h, h)
        assert pair.outputs_now()[0] == after[0]  # replayed from the checkpoint, bit-identical
        pair.ours.set_state(restored)
        for k in range(50, 80):
            pair.ours.do_step(k * h, h)
        assert pair.outputs_now()[0] == after[1]  # and from its serialised copy
        pair.ours.free_state(restored)
        pair.theirs.freeFMUState(their_state)
    finally:
        pair.close()


@pytest.mark.parametrize("version", [2, 3])
def test_one_status_check_raises_with_the_fmus_log(tmp_path, version):
    archive = open_fmu(ensure_fmu(FMUS / f"lag{SUFFIX[version]}"))
    fmu = instantiate(archive, "bad")
    try:
        apply_start(fmu, {"T": 0.0})
        fmu.enter_initialization_mode(start_time=0.0)
        with pytest.raises(FMICallError) as err:
            fmu.exit_initialization_mode()
        e = err.value
        assert e.status == 3 and e.function == f"fmi{version}ExitInitializationMode"
        assert any("T must be > 0" in line for line in e.log)
        message = str(e)
        assert "\n" not in message and "instance 'bad'" in message and "returned Error" in message
        assert "FMU says: [Error]" in message and "T must be > 0" in message
    finally:
        with fmu:
            pass
        archive.close()


def test_missing_binary_is_named(tmp_path):
    import zipfile

    src = ensure_fmu(FMUS / "lag.fmu")
    dst = tmp_path / "nobin.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if not info.filename.startswith("binaries/"):
                zout.writestr(info, zin.read(info))
    archive = open_fmu(dst)
    with pytest.raises(FMUError, match=r"nobin\.fmu: no binary for this platform: "
                                       r"expected binaries/.*/lag\.so; the FMU has no binaries"):
        instantiate(archive, "x")
    archive.close()
