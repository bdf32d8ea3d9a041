"""A HIL session: ``bench hil CASE.yaml [--arm]`` and ``bench hil motor-test``.

Usage: ``run_session("testcases/hil_roll_emulated.yaml", arm=True)`` -> :class:`SessionResult`.

Sequence (docs/design.md safety rules)::

    build the case once (its errors and imports before any hardware) ─▶ start the emulated rig
      (hil.emulated) ─▶ open CAN + serial ─▶ zero commands, streamed at the loop rate from now on
      ─▶ configure the BNO055 (NDOF) ─▶ I/O thread ─▶ pre-flight (IMU frames arriving and
      plausible, every ESC's Status heard) ─▶ [--arm] ─▶ the case's system with the plant
      replaced by the HILBridge, paced in real time ─▶ failsafe / end: zero commands for
      failsafe_s ─▶ stop the devices ─▶ timing, recording losses, verdict ─▶ close the log

Nothing non-zero is sent before ``--arm`` and a passed pre-flight, and the log holds the
``preflight`` event before the first non-zero command.  Every exit path the process controls
(normal end, a watchdog reason, an exception, Ctrl-C, SIGTERM) sends zero commands for
``failsafe_s`` (0.5 s) and closes the MCAP log.  A SIGKILL cannot be caught: there the ESC's own
command timeout (100 ms on the emulated ESC) stops the motors, and the emulated rig stops itself
(its liveness pipe closes).

The simulated parts of a case that are physical on a rig are removed: the command delay block is
set to 0 and the sensor noise to none (the hardware has its own), and the master steps at the
loop period (1 / hil.rate_hz).  The session records to MCAP like a simulation (wall-clock log
times), plus raw CAN frames (``/hil/can``), raw serial bytes (``/hil/serial``), per-period timing
(``/hil/timing/period``), the timing summary (``/hil/timing``) and the events ``preflight``,
``armed``, ``first_nonzero_command``, ``failsafe`` / ``session_end``; the recorder runs in a writer
process (:mod:`bench.recording.writer_process`): the loop and the links' threads only write
pre-packed records to its pipe, never wait for it and never share their GIL with its encoding.

Decisions
---------
While the devices are open the collector is held off (:class:`~bench.hil.realtime.GcHold`) and
every thread holds a real-time priority (main 20, zero stream 44, I/O 45, loop 50; the writer
process 30): a collection, or a thread preempted by another process while it holds the GIL,
stalls the threads that keep the ESCs fed for longer than their 100 ms command timeout.
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from bench.cases.build import build_case
from bench.cases.runner import record_path, run_case
from bench.cases.schema import load_case, resolve
from bench.cosim.master import Master
from bench.cosim.system import period_ticks_for
from bench.errors import BenchError, ConfigError, HardwareError, NonFiniteError, SimulationError
from bench.hil.bno055 import MODE_IMU, MODE_NDOF, Bno055, ImuMapping
from bench.hil.bridge import Envelope, HILBridge, HilIO
from bench.hil.can_link import CanLink
from bench.hil.config import HilConfig, load_hil
from bench.hil.dbc_esc import DbcEscCodec
from bench.hil.dronecan_esc import DroneCanCodec
from bench.hil.realtime import GcHold, RealtimePacer, current_scheduling, restore_scheduling, try_realtime
from bench.hil.serial_link import SerialLink
from bench.recording.writer_process import BUFFER_BYTES, PIPE_BYTES, RecordingProcess
from bench.workspace import log_file

#: the interpreter's thread switch interval during a session [s] (Python's default: 5 ms): a
#: thread waiting for the GIL (the loop, woken at its deadline) gets it within this long from a
#: thread in the middle of a step (the I/O thread decoding a burst); 0.1 ms is a fifth of the
#: miss tolerance at 1 kHz (ours)
SWITCH_INTERVAL_S = 0.0001
#: the recording's pipe and the writer process's buffer behind it [bytes] (~3 s and ~3 min of
#: a 1 kHz session); beyond them records are dropped and counted (SessionResult.recording),
#: never waited for
RECORD_PIPE_BYTES = PIPE_BYTES
RECORD_BUFFER_BYTES = BUFFER_BYTES
#: SCHED_FIFO priority of the writer process: below the loop (50), the I/O thread (45), the zero
#: stream (44) and the emulated rig (40), above every normal process (a starved writer drops)
WRITER_PRIORITY = 30


@dataclass
class SessionResult:
    """Outcome of a session (``--json`` prints it)."""

    case: str
    armed: bool
    exit_code: int
    reason: str | None = None
    detail: str = ""
    preflight: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    devices: dict = field(default_factory=dict)
    result: dict | None = None
    recording: dict = field(default_factory=dict)
    record: str | None = None
    rig_log: str | None = None
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """Plain JSON types (``bench hil --json``)."""
        return asdict(self)


# -- the emulated rig as a subprocess -------------------------------------------------------------
class RigProcess:
    """``bench emulate rig`` in its own process; :attr:`info` is its JSON line.

    The rig gets the read end of a liveness pipe (``--liveness-fd``); this process alone holds
    the write end, so the rig stops when this process ends, SIGKILL included (see
    :mod:`bench.hil.emulator`).
    """

    def __init__(self, cfg, *, log_path: Path, baud: int, mapping: dict | None = None):
        live_r, self._live_w = os.pipe()  # both non-inheritable: no other child holds the write end
        cmd = [sys.executable, "-m", "bench.cli", "emulate", "rig", "--baud", str(baud),
               "--plant", cfg.plant, "--esc-timeout", repr(cfg.esc_timeout_s), "--log", str(log_path),
               "--liveness-fd", str(live_r)]
        if not cfg.realtime:
            cmd.append("--no-realtime")
        if mapping is not None:  # the emulated chip is mounted as the case says the real one is
            cmd += ["--imu-mapping", json.dumps(mapping)]
        if cfg.command_delay_s is not None:
            cmd += ["--command-delay", repr(cfg.command_delay_s)]
        for f in cfg.faults:
            cmd += ["--fault", f]
        for k, v in cfg.params.items():
            cmd += ["--param", f"{k}={json.dumps(v)}"]
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self.log_path = log_path
        try:
            self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                         pass_fds=(live_r,),
                                         start_new_session=True)  # Ctrl-C goes to the bench, not the rig
        finally:
            os.close(live_r)
        ready, _, _ = select.select([self.proc.stdout], [], [], 30.0)
        line = self.proc.stdout.readline() if ready else ""
        try:
            self.info = json.loads(line)
        except json.JSONDecodeError:
            self.stop()
            err = self.proc.stderr.read().strip().splitlines()
            raise HardwareError("emulated rig did not start: " + (err[-1] if err else "no output")) from None

    def stop(self) -> None:
        """Close the liveness pipe (the rig stops by itself), then terminate, then kill after 3 s."""
        if self._live_w is not None:
            os.close(self._live_w)  # the rig sees end-of-file and stops by itself
            self._live_w = None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


# -- raw-frame recording --------------------------------------------------------------------------
class RawFrames:
    """The links' hooks: raw CAN frames (``/hil/can``) and serial bytes (``/hil/serial``) written
    to the recording's pipe as packed records (encoded in the writer process).

    Serial bytes are recorded one message per direction and transaction: the bytes read between
    two requests are joined (a paced 26-byte response arrives in many small reads).
    """

    def __init__(self, recorder: RecordingProcess):
        self.recorder = recorder
        self.can_hook = recorder.can_frame  #: the CAN link's frame hook (any thread)
        self._rx = bytearray()
        self._rx_t = 0

    def serial_hook(self, direction, t_ns, data):
        # called from the I/O thread only (the BNO055 driver's requests and reads)
        """The serial link's byte hook: join received bytes, write each request for ``/hil/serial``."""
        if direction == "rx":
            if not self._rx:
                self._rx_t = t_ns
            self._rx += data
            return
        self.flush_rx()
        self.recorder.serial_bytes("tx", t_ns, data)

    def flush_rx(self) -> None:
        """Write the received bytes joined so far as one ``/hil/serial`` message."""
        if self._rx:
            data, self._rx = bytes(self._rx), bytearray()
            self.recorder.serial_bytes("rx", self._rx_t, data)


# -- the session ---------------------------------------------------------------------------------
class Session:
    """Devices, recorder, safety state of one ``bench hil`` run (use :func:`run_session`)."""

    def __init__(self, case_file, *, arm: bool, record: bool = True, duration_s: float | None = None,
                 log=None, log_suffix: str = "_hil", log_dir=None):
        self.case_file = Path(case_file)
        self.log_dir = log_dir  # None: bench.workspace.log_dir()
        if not self.case_file.exists():
            raise ConfigError(f"{case_file}: case file not found")
        self.case = load_case(case_file)
        self.cfg: HilConfig = load_hil(self.case, case_file)
        self.arm = arm
        self.duration_s = duration_s or self.cfg.duration_s or self.case.duration_s
        self.record = record
        self.log = log or (lambda msg: print(f"bench hil: {msg}", file=sys.stderr, flush=True))
        self.stop_flag = threading.Event()
        self.rig: RigProcess | None = None
        self.can = self.serial = self.io = None
        self.recorder = None     # RecordingProcess: the session log, written by a writer process
        self.raw = None          # RawFrames (the links' hooks)
        self.mono0_ns = time.monotonic_ns()
        self.out = SessionResult(case=self.case.name, armed=arm, exit_code=0)
        self.preflight_passed = False
        self.log_suffix = log_suffix
        self.gc_hold = GcHold()  # no collector pauses while the devices are open
        self.pacer = None        # RealtimePacer of the flight
        self.bridge = None       # HILBridge of the flight
        self.result = None       # CaseResult of fly() (None: not flown, or specs not evaluated)
        self.run_result = None   # RunResult of fly_system()
        self.plant_ports = None  # (inputs, outputs, output_groups) of the case's plant (check_case)
        self._saved_sched = None  # the main thread's scheduling before the devices opened
        self._old_handlers: dict = {}

    # -- events ------------------------------------------------------------------------------
    def t_rel(self) -> float:
        """Seconds since the session started (the log's time base)."""
        return (time.monotonic_ns() - self.mono0_ns) * 1e-9

    def event(self, kind: str, **fields) -> None:
        """Record a session event now (from any thread; never waits)."""
        if self.recorder is not None:
            self.recorder.event(self.t_rel(), kind, **fields)

    # -- setup -------------------------------------------------------------------------------
    def _signals(self) -> None:
        def handler(signum, frame):
            self.stop_flag.set()

        self._old_handlers = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def _restore_signals(self) -> None:
        for s, h in self._old_handlers.items():
            signal.signal(s, h)
        self._old_handlers = {}

    def open(self) -> None:
        """Start the rig (emulated), the log, the links and the zero stream; configure the IMU."""
        cfg = self.cfg
        self.gc_hold.hold()  # before any command is sent (see GcHold)
        can_cfg = cfg.can.model_dump()
        imu_port = cfg.imu.port
        if cfg.emulator is not None:
            # a name from the case file, so only inside the log folder
            log_path = log_file(self.case_file, ".jsonl" if cfg.emulator.log else "_rig.jsonl",
                                name=cfg.emulator.log and cfg.emulator.log.removesuffix(".jsonl"),
                                field="hil.emulated.log", folder=self.log_dir)
            if log_path.exists():
                log_path.unlink()
            self.rig = RigProcess(cfg.emulator, log_path=log_path, baud=cfg.imu.baud,
                                  mapping=cfg.imu.mapping.model_dump())
            self.out.rig_log = str(log_path)
            can_cfg.update(interface="slcan", channel=self.rig.info["can"]["channel"])
            imu_port = self.rig.info["serial"]
            self.log(f"emulated rig pid {self.rig.info['pid']}: CAN slcan {can_cfg['channel']}, "
                     f"IMU {imu_port}")
        # from now on (after the rig process started: it must not inherit it) every thread of
        # the session holds a real-time priority (the loop raises this one to 50 while it runs):
        # a thread holding the GIL must not be preempted by other processes while the zero
        # stream or the I/O thread wait for it
        self._saved_sched = current_scheduling()
        if cfg.realtime_priority:
            try_realtime(priority=20)
        if self.record:
            self._open_recorder()
        hook_can = self.raw.can_hook if (cfg.record_raw and self.raw is not None) else None
        hook_ser = self.raw.serial_hook if (cfg.record_raw and self.raw is not None) else None
        options = dict(can_cfg.pop("options") or {})
        if can_cfg.get("bitrate") is not None and can_cfg["interface"] not in ("virtual", "udp_multicast"):
            options["bitrate"] = can_cfg["bitrate"]
        send_timeout = options.pop("send_timeout_s", None)
        self.can = CanLink.open(can_cfg["interface"], can_cfg["channel"], hook=hook_can, **options)
        self.can.send_timeout_s = cfg.can.send_timeout_s if send_timeout is None else send_timeout
        self.serial = SerialLink.open(imu_port, baudrate=cfg.imu.baud, timeout=0.005, hook=hook_ser)
        if cfg.esc.protocol == "dronecan":
            codec = DroneCanCodec(node_id=cfg.esc.node_id, priority=cfg.esc.priority, decode_every=10)
        else:
            codec = DbcEscCodec(resolve(cfg.esc.dbc, self.case_file) if cfg.esc.dbc else None)
        m = cfg.imu.mapping
        mapping = ImuMapping.from_config(m.model_dump())
        imu = Bno055(self.serial, mapping, timeout_s=cfg.imu.timeout_s)
        self.io = HilIO(self.can, codec, imu, motors=cfg.esc.motors, rate_hz=cfg.rate_hz,
                        fusion_rate_hz=cfg.imu.fusion_rate_hz, ramp_per_s=cfg.limits.ramp_per_s,
                        imu_baud=cfg.imu.baud, realtime=cfg.realtime_priority)
        # zero commands first, and from now on at the loop rate until the loop takes over: an
        # ESC left spinning by a killed session stops, and no ESC's command timeout fires
        self.io.send_zero()
        self.io.start_zero_stream()
        try:
            imu.configure(MODE_NDOF if cfg.imu.mode == "ndof" else MODE_IMU)
        except HardwareError as exc:
            problem = f"IMU: {exc}"
            self.out.preflight = {"passed": False, "problems": [problem]}
            self.event("preflight", passed=False, problems=[problem])
            raise HardwareError(f"pre-flight failed: {problem}") from None
        self.event("imu_configured", mode=cfg.imu.mode, mapping=m.model_dump())
        self.io.start()

    def _open_recorder(self) -> None:
        path = record_path(self.case, self.case_file, self.log_dir)
        if path is None:
            return
        if not str(self.case.record).endswith(".mcap"):
            path = path.with_name(path.stem + self.log_suffix + ".mcap")
        meta = {"case": self.case.name, "case_file": str(self.case_file), "mode": "hil",
                "armed": str(self.arm), "hil": self.cfg.model_dump_json()}
        # small chunks (100 loop periods, at most 0.2 s, 64 KiB; ours): the data a killed writer
        # loses stays small, and so does the writer's memory
        chunk_s = min(0.2, max(0.01, 100.0 / self.cfg.rate_hz))
        # the session's clock origin: events and raw frames are timed from it, their log time is
        # the wall clock taken with it
        self.mono0_ns, wall0_ns = time.monotonic_ns(), time.time_ns()
        self.recorder = RecordingProcess(
            path, metadata=meta, attachments={self.case_file.name: self.case_file}, wall_clock=True,
            chunk_s=chunk_s, chunk_bytes=64 * 1024, mono0_ns=self.mono0_ns, wall0_ns=wall0_ns,
            priority=WRITER_PRIORITY if self.cfg.realtime_priority else None,
            pipe_bytes=RECORD_PIPE_BYTES, buffer_bytes=RECORD_BUFFER_BYTES)
        self.raw = RawFrames(self.recorder)
        self.out.record = str(path)

    # -- pre-flight --------------------------------------------------------------------------
    def open_checked(self) -> tuple[str, str] | None:
        """Open the devices and run the pre-flight checks.

        Returns ``None`` when they passed, ``("operator_stop", detail)`` when SIGINT/SIGTERM came
        during them; raises :class:`HardwareError` when they failed.
        """
        self.open()
        pf = self.preflight()
        if pf["passed"]:
            return None
        if self.stop_flag.is_set():
            return "operator_stop", "SIGINT/SIGTERM during pre-flight"
        raise HardwareError("pre-flight failed: " + "; ".join(pf["problems"]))

    def preflight(self) -> dict:
        """Wait (the zero stream running) until the IMU and every ESC are heard, then check plausibility."""
        cfg, io = self.cfg, self.io
        pf = cfg.preflight
        period = 1.0 / cfg.rate_hz
        escs = sorted(set(cfg.esc.motors))
        t_end = time.monotonic() + pf.timeout_s
        while time.monotonic() < t_end and not self.stop_flag.is_set():
            if io.can_failed:
                break
            sample, n = io.latest()
            if n >= pf.imu_samples and io.esc_heard() >= set(escs):
                break
            time.sleep(period)
        sample, n = io.latest()
        g = 9.81
        checks = {"imu_samples": n, "imu_errors": io.imu_errors, "esc_heard": sorted(io.esc_heard()),
                  "esc_expected": escs, "can_ok": not io.can_failed}
        problems = []
        if io.can_failed:
            problems.append(f"CAN send failed: {self.can.last_error}")
        if n < pf.imu_samples:
            problems.append(f"IMU: expected >= {pf.imu_samples} samples in {pf.timeout_s:g} s, got {n}"
                            + (f" (last error: {io.last_imu_error})" if io.last_imu_error else ""))
        if sample is not None:
            acc = math.sqrt(sum(a * a for a in sample.acc))
            checks.update(phi=sample.phi, theta=sample.theta, acc_norm=acc)
            vals = [sample.phi, sample.theta, sample.psi, sample.p, sample.q, sample.r, *sample.acc]
            if not all(math.isfinite(v) for v in vals):
                problems.append("IMU: non-finite values")
            if abs(sample.phi) > pf.max_tilt_rad or abs(sample.theta) > pf.max_tilt_rad:
                problems.append(f"IMU: tilt at rest expected below {pf.max_tilt_rad:g} rad, got "
                                f"phi {sample.phi:.3f}, theta {sample.theta:.3f}")
            if abs(acc / g - 1) > pf.gravity_tolerance:
                problems.append(f"IMU: |acc| at rest expected {g} m/s2 +- {pf.gravity_tolerance:.0%}, "
                                f"got {acc:.2f}")
        missing = sorted(set(escs) - io.esc_heard())
        if missing:
            problems.append(f"ESC: no Status from ESC index {missing} (expected {escs})")
        if self.stop_flag.is_set():
            problems.append("operator stop during pre-flight")
        checks["esc_command_timeout_s"] = cfg.esc.command_timeout_s
        checks["passed"] = not problems
        checks["problems"] = problems
        self.preflight_passed = not problems
        self.out.preflight = checks
        self.event("preflight", **{k: v for k, v in checks.items()})
        return checks

    # -- failsafe ----------------------------------------------------------------------------
    def hold_zero(self, seconds: float) -> None:
        """Send zero commands at the loop rate for ``seconds`` (failsafe and every exit)."""
        if self.io is None:
            return
        period = 1.0 / self.cfg.rate_hz
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.io.send_zero()
            time.sleep(period)

    def stop_devices(self) -> None:
        """Stop the I/O threads, close the links, stop the rig (idempotent; after the zeros)."""
        for step in (lambda: self.io and self.io.stop(), lambda: self.can and self.can.close(),
                     lambda: self.serial and self.serial.close(), lambda: self.rig and self.rig.stop()):
            try:
                step()
            except Exception:  # noqa: BLE001 - close everything that can be closed
                pass
        if self.raw is not None:
            self.raw.flush_rx()

    def recording_summary(self) -> dict:
        """What the log holds and what it lost: items dropped per topic with their time range [s].

        Raises the recording's own error (disk full, I/O error, the writer process died) if it
        failed."""
        r = self.recorder
        if r is None:
            return {}
        st = r.sync()

        def rel(ns):  # [s] since the session's clock origin
            return round((ns - self.mono0_ns) * 1e-9, 6)

        dropped = {k: {"count": d["count"], "first_s": rel(d["first_ns"]), "last_s": rel(d["last_ns"])}
                   for k, d in st["dropped"].items()}
        total = sum(d["count"] for d in dropped.values())
        capacity = r.pipe_bytes + r.buffer_bytes
        if dropped:
            where = ", ".join(f"{k} {d['count']} in {d['first_s']:.3f}-{d['last_s']:.3f} s"
                              for k, d in dropped.items())
            self.out.notes.append(f"recording: {total} messages dropped (writer queue full, "
                                  f"{capacity} bytes): {where}")
        return {"dropped": total, "dropped_by_topic": dropped, "queue_capacity_bytes": capacity,
                "queue_high_water_bytes": st["high_water_bytes"], "writer_pid": r.pid}

    def close(self) -> None:
        """Stop the devices, let the writer process finish the log and stop (never raises: a
        recording error was reported by :meth:`recording_summary`)."""
        self.stop_devices()
        if self.recorder is not None:
            try:
                self.recorder.close()
            except Exception:  # noqa: BLE001 - reported by recording_summary (a failed log is .partial.mcap)
                pass
        self._restore_signals()
        restore_scheduling(self._saved_sched)
        self._saved_sched = None
        self.gc_hold.release()

    # -- the flight ---------------------------------------------------------------------------
    def _bridge(self, inputs=None, outputs=None, output_groups=None):
        cfg = self.cfg
        step_s = 1.0 / cfg.rate_hz
        stale_s = cfg.imu.stale_periods * max(step_s, 1.0 / cfg.imu.fusion_rate_hz)
        n_periods = int(self.duration_s * cfg.rate_hz) + 10
        self.pacer = RealtimePacer(step_s, grace=10, max_periods=n_periods + 10,
                                   realtime=cfg.realtime_priority, cpu=cfg.cpu)
        self.bridge = HILBridge("plant", io=self.io, inputs=inputs, outputs=outputs,
                                armed=self.arm and self.preflight_passed, max_command=cfg.limits.max_command,
                                imu_stale_s=stale_s, esc_silent_s=cfg.esc.status_timeout_s,
                                envelope=Envelope(**cfg.envelope.model_dump()), stop_flag=self.stop_flag,
                                on_event=self.event, lateness_ns=self.pacer.current_lateness_ns)
        if output_groups:
            self.bridge.output_groups = output_groups
        self.pacer.prepare()
        observers = [self.recorder.observer()] if self.recorder is not None else []
        self.event("armed" if self.bridge.armed else "dry_run", armed=self.bridge.armed,
                   rate_hz=cfg.rate_hz, duration_s=self.duration_s)
        return self.bridge, observers

    def hil_case(self):
        """The case as flown on a rig: no simulated delay or sensor noise (both are physical
        there), stepped at the loop period, for the session's duration."""

        cfg, case = self.cfg, self.case
        step_s = 1.0 / cfg.rate_hz
        sensors = case.sensors.model_copy(update={"noise": {}})
        if period_ticks_for(sensors.rate_hz, step_s) is None:
            sensors = sensors.model_copy(update={"rate_hz": cfg.rate_hz})
        return case.model_copy(update={"delay_s": 0.0, "step_s": step_s, "sensors": sensors,
                                       "duration_s": self.duration_s})

    def check_case(self) -> None:
        """Build the case's system once, with its own plant, before any device opens.

        Every error in the case (controller, estimator, plant) is found before the hardware is
        touched, and every module the flight needs is loaded now: importing them (control,
        scipy, matplotlib: ~800 modules) holds the GIL for tens of milliseconds at a time, which
        would stall the zero stream while the bench is armed.  The plant's ports are kept for
        the bridge.
        """

        built = build_case(self.hil_case(), self.case_file)
        plant = built.system.blocks["plant"]
        self.plant_ports = (plant.inputs, plant.outputs, plant.output_groups)
        for block in built.system.blocks.values():
            try:
                block.terminate()
            except Exception:  # noqa: BLE001 - only built to be checked
                pass

    def fly(self) -> None:
        """The case's system with the plant replaced by the bridge, through the case runner."""

        case = self.case
        if self.plant_ports is None:
            self.check_case()
        bridge, observers = self._bridge(*self.plant_ports)
        try:
            result = run_case(self.case_file, case=self.hil_case(), record=False, write_json=False,
                              plant_override=bridge, observers=observers, pacer=self.pacer)
        except (BenchError, NonFiniteError, KeyboardInterrupt):
            raise
        except Exception as exc:
            # a failsafe, a dry run or a --duration shorter than the case can end the run before
            # the case's step event, where the spec evaluation has nothing to measure: the
            # session's outcome stands, the specs are reported as not evaluated
            if not (bridge.failsafe_reason or not bridge.armed or self.duration_s < case.duration_s):
                raise
            self.out.notes.append(f"specs not evaluated: the run ended before the step event could be "
                                  f"measured ({type(exc).__name__})")
            result = None
        finally:
            self.pacer.stop()
        if result is not None:
            self.out.result = result.as_dict()
        if bridge.failsafe_reason:
            self.out.reason, self.out.detail = bridge.failsafe_reason, bridge.failsafe_detail
        self.result = result

    def fly_system(self, factory) -> None:
        """Fly ``factory(bridge) -> System`` (benchmarks, tests, systems without a case runner)."""

        bridge, observers = self._bridge()
        system = factory(bridge)
        try:
            res = Master(system).run(self.duration_s, observers=observers, pacer=self.pacer, history=True)
        finally:
            self.pacer.stop()
        self.run_result = res
        self.out.result = {"ticks": res.ticks, "stop_time_s": res.stop_time, "stopped_by": res.stopped_by}
        if bridge.failsafe_reason:
            self.out.reason, self.out.detail = bridge.failsafe_reason, bridge.failsafe_detail

    def timing(self) -> None:
        """Put the pacer's timing summary in the result, its notes and the log (``/hil/timing``)."""
        p = self.pacer
        if p is None:
            return
        st = p.stats(self.cfg.rate_hz)
        self.out.timing = st.as_dict()
        self.out.notes += st.notes
        if st.misses:
            self.out.notes.append("timing: " + st.line())
        if self.recorder is not None:
            n = min(p.n, p.lateness.size)
            t0 = (p.t0_ns or self.mono0_ns) - self.mono0_ns
            self.recorder.call("timing", t0, p.period_ns, p.lateness[:n], p.exec_ns[:n], p.missed[:n],
                               st.as_dict(), time.monotonic_ns() - self.mono0_ns)


def run_session(case_file, *, arm: bool = False, record: bool = True, duration_s: float | None = None,
                log=None, system_factory=None, keep=None, log_dir=None) -> SessionResult:
    """Run ``bench hil CASE.yaml [--arm]``; see the module docstring.  Never raises after the
    devices are open without first sending zero commands for ``failsafe_s``."""
    s = Session(case_file, arm=arm, record=record, duration_s=duration_s, log=log, log_dir=log_dir)
    s._signals()
    reason = detail = None
    switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        if system_factory is None:
            s.check_case()  # before the devices: errors and imports now, not while armed
        try:
            stopped = s.open_checked()
            if stopped:
                reason, detail = stopped
            elif arm:
                s.log("pre-flight passed; ARMED")
            else:
                s.log("pre-flight passed; not armed (dry run: every command sent is zero)")
            if reason is None:
                s.fly() if system_factory is None else s.fly_system(system_factory)
                reason, detail = s.out.reason, s.out.detail
        except NonFiniteError as exc:
            reason, detail = "nonfinite_command", str(exc)
        except KeyboardInterrupt:
            reason, detail = "operator_stop", "KeyboardInterrupt"
        except BenchError as exc:
            s.out.reason = "error"
            s.hold_zero(s.cfg.failsafe_s)
            s.event("failsafe", reason="error", detail=str(exc), zero_for_s=s.cfg.failsafe_s)
            raise
        except Exception as exc:
            s.hold_zero(s.cfg.failsafe_s)
            s.event("failsafe", reason="error", detail=f"{type(exc).__name__}: {exc}")
            # one line for the user (zero commands were sent, the log is closed below)
            raise SimulationError(f"HIL session {s.case.name}: {type(exc).__name__}: {exc}; "
                                  f"zero commands sent for {s.cfg.failsafe_s:g} s") from exc
        s.hold_zero(s.cfg.failsafe_s)
        s.stop_devices()  # nothing more is sent or recorded from the devices: the counts are final
        s.out.reason, s.out.detail = reason, detail or ""
        s.timing()
        if s.io is not None:
            s.out.devices = s.io.stats()
        s.out.recording = s.recording_summary()
        if reason is not None:
            s.event("failsafe", reason=reason, detail=detail or "", zero_for_s=s.cfg.failsafe_s)
            s.log(f"FAILSAFE {reason}: {detail}; zero commands sent for {s.cfg.failsafe_s:g} s")
            s.out.exit_code = 1
        else:
            s.event("session_end", armed=s.bridge.armed)
            res = s.result
            s.out.exit_code = res.exit_code if (res is not None and s.bridge.armed) else 0
        if s.recorder is not None:
            s.recorder.call("metrics", {"hil": {k: v for k, v in s.out.as_dict().items() if k != "result"},
                                        **(s.out.result or {})})
    finally:
        s.close()
        sys.setswitchinterval(switch)
        if keep is not None:
            keep.append(s)  # tests and benchmarks look at the bridge, pacer and run
    return s.out


def run_motor_test(case_file, *, motor: int, arm: bool, log=None, log_dir=None) -> SessionResult:
    """Spin motor ``motor`` (1..4) at ``hil.motor_test.command`` for its duration, then zero."""
    if not 1 <= motor <= 4:
        raise ConfigError(f"--motor: expected 1..4, got {motor}")
    if not arm:
        raise ConfigError("motor-test spins a motor: it needs --arm")
    s = Session(case_file, arm=arm, record=True, log=log, log_suffix="_motor_test", log_dir=log_dir)
    s._signals()
    reason = detail = None
    try:
        try:
            stopped = s.open_checked()
            if stopped:
                reason, detail = stopped
            else:
                s.log("pre-flight passed; ARMED for the motor test")
                reason, detail = _spin(s, motor)
        finally:
            s.hold_zero(s.cfg.failsafe_s)
        s.stop_devices()
        s.out.reason, s.out.detail = reason, detail or ""
        s.out.devices = s.io.stats() if s.io else {}
        s.out.recording = s.recording_summary()
        s.event("failsafe" if reason else "session_end", reason=reason, motor=motor)
        s.out.exit_code = 1 if reason else 0
        s.out.notes.append(f"motor test M{motor}")
    finally:
        s.close()
    return s.out


def _spin(s: Session, motor: int) -> tuple[str | None, str | None]:
    cfg = s.cfg
    period = 1.0 / cfg.rate_hz
    target = min(cfg.motor_test.command, cfg.limits.max_command)
    s.event("motor_test", motor=motor, command=target, duration_s=cfg.motor_test.duration_s)
    s.log(f"motor test: M{motor} at M* = {target:g} for {cfg.motor_test.duration_s:g} s")
    escs = sorted(set(cfg.esc.motors))
    m_star = [0.0, 0.0, 0.0, 0.0]
    m_star[motor - 1] = target  # the ramp brings it up
    s.io.stream_zeros(False)
    try:
        t_end = time.monotonic() + cfg.motor_test.duration_s
        while time.monotonic() < t_end:
            if s.stop_flag.is_set():
                return "operator_stop", "SIGINT/SIGTERM"
            ok, _ = s.io.send_m_star(m_star)
            if not ok:
                return "can_error", str(s.can.last_error)
            age = s.io.oldest_status_age_s(escs)
            if age > cfg.esc.status_timeout_s:
                return "esc_silent", f"no ESC Status for {age:.2f} s"
            time.sleep(period)
        return None, None
    finally:
        s.io.send_zero()
        s.io.stream_zeros(True)
