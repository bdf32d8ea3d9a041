"""Round trip through the bench's own plant: records made by the quadrotor plant FMU
(fmus/quadrotor, built here; eq. 8 motor lags) with changed parameters, played through the
co-simulation master -> bench identify -> parameter file -> the plant again (the FMU with
``fmu_start(file)`` and the Python plant with ``params=file``) -> the same records within the noise.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from sysid_records import write_csv

from bench.blocks.delay import Delay
from bench.blocks.fmu import FMUBlock
from bench.blocks.sources import Table
from bench.cli import main
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.plants.fmu_description import fmu_start
from bench.plants.quadrotor import QuadrotorBlock
from bench.vehicle import load_vehicle

STEP = 1e-3
SIGMA = 0.1  # load-cell noise [N]
#: the "real" vehicle: not the paper's motor (ours)
TRUE = {"thrust_gain_n": 7.6, "motor_cutoff_rad_s": 22.0, "delay_s": {"altitude": 0.042}}


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory):
    from bench.blocks.fmu_build import build_fmu

    src = Path(__file__).resolve().parents[2] / "fmus" / "quadrotor"
    return build_fmu(src, fmi_version=2, out=tmp_path_factory.mktemp("fmu") / "quadrotor.fmu")


def fly(command_csv, stop_s, vehicle, *, fmu=None, delay_s=0.0):
    """M_cmd from ``command_csv`` -> transport delay -> all four motors; thrust of motor 1.

    ``vehicle``: VehicleParams; the plant is the FMU at ``fmu``, or the Python plant when None.
    """
    cmd = Table("cmd", path=str(command_csv), column="m_cmd", interpolation="zoh")
    first = float(np.loadtxt(command_csv, delimiter=",", skiprows=1, max_rows=1)[1])
    system = System(step_s=STEP)
    system.add(cmd)
    system.add(Delay("lag", delay_s=delay_s, initial=first, interpolate=True))
    if fmu is None:
        system.add(QuadrotorBlock("plant", params=vehicle, rig="altitude", input_mode="motors",
                                  thrust0=0.0))
    else:
        system.add(FMUBlock("plant", fmu, start=fmu_start(vehicle, rig="altitude", input_mode="motors",
                                                          thrust0=[0.0] * 4)))
    system.connect("cmd.y", "lag.u")
    for i in range(1, 5):
        system.connect("lag.y", f"plant.m{i}_cmd")
    res = Master(system).run(stop_s)
    return res.time, res["cmd.y"], res["plant.thrust_1"]


def _identify(capsys, *argv):
    assert main(["identify", *argv, "--json"]) == 0
    out, err = capsys.readouterr()
    return json.loads(out)


@pytest.mark.slow
def test_plant_records_identify_and_reproduce(tmp_path, capsys, plant_fmu):
    rng = np.random.default_rng(21)
    truth = load_vehicle(overrides=TRUE)
    # excitation files written by the bench itself (Table 2 signals, shortened to 20 s)
    chirp_csv, square_csv = tmp_path / "chirp.csv", tmp_path / "square.csv"
    assert main(["excite", "chirp", "--duration", "20", "-o", str(chirp_csv)]) == 0
    assert main(["excite", "square-chirp", "--duration", "20", "-o", str(square_csv)]) == 0
    t, step_u = np.arange(3001) * STEP, np.where(np.arange(3001) * STEP >= 1.0, 0.6, 0.5)
    step_csv = write_csv(tmp_path / "step_cmd.csv", time=t, m_cmd=step_u)
    capsys.readouterr()

    # "measured" records: the true plant, no delay on the stand for the motor model (Sec. 3.1.4),
    # the true delay for the step record (Sec. 3.1.5), load-cell noise on every thrust
    records = {}
    for name, csv, stop, delay in (("chirp", chirp_csv, 20.0, 0.0), ("square", square_csv, 20.0, 0.0),
                                   ("step", step_csv, 3.0, TRUE["delay_s"]["altitude"])):
        tt, u, thrust = fly(csv, stop, truth, fmu=plant_fmu, delay_s=delay)
        y = thrust + rng.normal(0.0, SIGMA, thrust.shape)
        records[name] = (tt, u, y, write_csv(tmp_path / f"{name}_rec.csv", time=tt, m_cmd=u, thrust=y))

    p1, p2 = tmp_path / "motor.yaml", tmp_path / "vehicle.yaml"
    motor = _identify(capsys, "motor", "--data", records["chirp"][3], "--validate",
                      records["square"][3], "-o", str(p1))
    delay = _identify(capsys, "delay", "--data", records["step"][3], "--input", "m_cmd",
                      "--output", "thrust", "--axis", "altitude", "--base", str(p1), "-o", str(p2))
    assert motor["cutoff_rad_s"] == pytest.approx(22.0, rel=0.03)
    assert motor["gain"] == pytest.approx(7.6, rel=0.02)
    assert delay["delay_s"] == pytest.approx(0.042, abs=0.004)

    identified = load_vehicle(p2)
    assert identified.delay_s.altitude == pytest.approx(delay["delay_s"], rel=1e-5)
    assert identified.motor_cutoff_rad_s == pytest.approx(motor["cutoff_rad_s"], rel=1e-5)

    # the plant (FMU and Python) with the identified file reproduces every record within the
    # noise; the paper's vehicle does not (so this check can fail)
    paper_vehicle = load_vehicle()
    for name, (tt, u, y, _) in records.items():
        d = identified.delay_s.altitude if name == "step" else 0.0
        settled = tt > 0.3  # thrust0 = 0 at start in all: the first 0.3 s is the same spin-up
        for fmu in (plant_fmu, None):
            _, _, replay = fly(records[name][3], tt[-1], identified, fmu=fmu, delay_s=d)
            rms = float(np.sqrt(np.mean((y - replay)[settled] ** 2)))
            assert rms < 1.05 * SIGMA, (name, fmu, rms)
        _, _, paper = fly(records[name][3], tt[-1], paper_vehicle, fmu=plant_fmu, delay_s=d)
        rms_paper = float(np.sqrt(np.mean((y - paper)[settled] ** 2)))
        assert rms_paper > 2 * SIGMA, (name, rms_paper)


def test_identify_from_a_bench_mcap_log(tmp_path, capsys):
    """A run recorded by the bench's MCAP recorder is a --data record (signals as TOPIC:FIELD)."""
    from bench.recording.recorder import Recorder

    exc = tmp_path / "chirp.csv"
    assert main(["excite", "chirp", "--duration", "8", "-o", str(exc)]) == 0
    system = System(step_s=STEP)
    system.add(Table("cmd", path=str(exc), column="m_cmd", interpolation="zoh"))
    system.add(QuadrotorBlock("plant", params=load_vehicle(overrides=TRUE), rig="altitude",
                              input_mode="motors"))
    for i in range(1, 5):
        system.connect("cmd.y", f"plant.m{i}_cmd")
    log = tmp_path / "run.mcap"
    with Recorder(log) as rec:
        Master(system).run(8.0, observers=[rec])
    capsys.readouterr()
    res = _identify(capsys, "motor", "--data", str(log), "--input", "/cmd:y",
                    "--output", "/plant/motors:thrust_1")
    # noise-free plant output: the fit is the plant's own eq. (8) lag
    assert res["cutoff_rad_s"] == pytest.approx(22.0, rel=1e-4)
    assert res["gain"] == pytest.approx(7.6, rel=1e-4)
    assert res["fit_percent"] > 99.9


@pytest.mark.parametrize("delay, over", [(0.06, None),
                                         (0.035, {"ixx_kg_m2": 0.041, "motor_cutoff_rad_s": 24.5})],
                         ids=["paper", "other"])
@pytest.mark.parametrize("every", [1, 10], ids=["1kHz", "100Hz"])
def test_roll_delay_on_the_roll_rig(delay, over, every):
    """Fig. 22: roll-torque command step -> delay -> plant on the roll rig; the roll angle as the
    BNO055 reports it (1/16 degree steps, 100 Hz fusion), fitted with 2 integrators."""
    from bench.blocks.sources import Step
    from bench.sysid.delay import estimate_delay

    system = System(step_s=STEP)
    system.add(Step("cmd", time_s=0.5, initial=0.0, final=0.02))
    system.add(Delay("lag", delay_s=delay))
    system.add(QuadrotorBlock("plant", rig="roll", overrides=over))
    system.connect("cmd.y", "lag.u")
    system.connect("lag.y", "plant.tau_x_cmd")
    r = Master(system).run(1.0)
    lsb = np.radians(1 / 16)
    phi = np.round(r["plant.phi"] / lsb) * lsb
    fit = estimate_delay(r.time[::every], r["cmd.y"][::every], phi[::every], integrators=2,
                         max_delay_s=0.3)
    assert fit.delay_s == pytest.approx(delay, abs=0.005)
