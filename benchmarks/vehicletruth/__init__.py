"""An independent truth of the whole quadrotor: closed-loop flights and test-stand records.

    from benchmarks.vehicletruth import FlightSpec, simulate, write_record, CONCEALED, dev_twins
    rec = simulate(FlightSpec(name="f1", category="clean", seed=1, duration_s=60))
    write_record(rec, "out/")               # out/f1.csv + out/f1.json (the sidecar: the user's card)
    for spec, expect in dev_twins(1): ...   # tune on twins, never on CONCEALED

Written apart from the model it checks: it reads only the paper (Hong et al. 2023, eq. 1-11 and
28-31), the vehicle file ``fmus/quadrotor/params.yaml`` (through ``bench.vehicle``) and the field
notes on vehicle diagnosis and on the BNO055, and imports nothing else from ``bench``.

**What it simulates** (``kernel.c``, fixed-step RK4 at 0.5 ms, compiled on first use):

* a 6-DOF rigid body in NED with ZYX Euler angles: eq. 1 (position), eq. 2 (Euler rates), eq. 3
  (body velocity, gravity, thrust along -z_B), eq. 4 with the gyroscopic term -w x (I w);
* four first-order motors (eq. 8-9, w_m = 15.36 rad/s): thrust T_i and drag torque
  Q_i = (b_d / b_T) T_i, M2 and M4 giving +tau_z; mixing eq. 10, each M_cmd clamped to [0, 1];
* a delay per axis command before the mixing (60 ms roll/pitch/yaw, 0 collective);
* sensors: BNO055-like fused Euler (100 Hz, held, 5 ms fusion lag, 1/16 deg or 1/900 rad steps),
  gyro with white noise, accelerometer (body specific force at the IMU), a height sensor;
* our flight controller (``controller.py``: cascaded PID designed against eq. 28-31 with the delay)
  at the log rate (100-500 Hz), or on a test stand (one axis free, Fig. 31) closed-loop steps or an
  open-loop chirp.

**Effects** it can hide (``spec.CATALOGUE``, the contract's vocabulary): per-motor efficiency, CG
offset, IMU mounting rotation, gyro and accelerometer bias, thrust drift, rotational drag, per-motor
lag, per-axis delay, output quantisation and lag, and the single-axis input-side effects on an axis
(saturation, rate limit, deadzone, bias, gain error, backlash, actuator lag; Coulomb friction and
viscous damping on stands).  Physics deliberately *not* in the catalogue (``spec.OUT_OF_CATALOGUE``):
a bent motor mount, ground effect, flexing propellers, an IMU board mode, wind gusts, rotor inertia
(gyroscopic and spin-up torques), unequal roll/pitch inertia.

**The concealed set** (``concealed.py``), frozen 2026-12-18 08:31 UTC before any diagnosis ran
on it: 101 records, ``spec.category`` one of ``clean`` (22 multi-axis flights: steps, chirps,
mixed, gentle; 100-500 Hz; degree and radian mode; axis or motor commands; 40-90 s), ``vehicle``
(34: every vehicle-level effect on a full flight, several magnitudes), ``axis`` (15: single-axis
input-side effects on a flight axis), ``two_effects`` (8), ``tie`` (3: records that by
construction cannot separate the truth from ``expect.alternatives``), ``ooc`` (7: physics not in
the catalogue; right is ``unexplained`` or only entries in ``expect.alternatives``) and ``stand``
(12 test-stand records, 5 clean).  ``dev_twins(k)`` gives the same specs with seeds + k * 100000
(names ``dev<k>_vt...``): tune on those only.  ``python -m benchmarks.vehicletruth --dev K --out
DIR`` writes twins with their ``expect.json``.

**Adding a set**: never edit a frozen entry, its seed, or anything in the simulator that moves a
frozen record (``tests/vehicletruth/test_frozen.py`` compares every record with its fingerprint
from the freeze).  Append a new tuple in ``concealed.py`` with fresh seeds and opaque names,
write its freeze time (UTC) there before any diagnosis runs on it, add its fingerprints, and
score it separately.
"""

from .concealed import CONCEALED, dev_twins
from .flight import simulate
from .record import Record, read_record, write_record
from .spec import Expect, FlightSpec, Maneuver, Nominal, Sensors

__all__ = ["CONCEALED", "Expect", "FlightSpec", "Maneuver", "Nominal", "Record", "Sensors",
           "dev_twins", "read_record", "simulate", "write_record"]
