"""bench identify / bench excite end to end: JSON keys, parameter files, plots, one-line errors."""

import json

import numpy as np
import pytest
from sysid_records import PAPER, chirp, delayed_step, lag_record, pendulum_periods, stand_points, write_csv

from bench.cli import main
from bench.vehicle import load_vehicle


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_pendulum_json_and_params_file(tmp_path, capsys):
    L = np.arange(1, 9) * 0.025
    data = write_csv(tmp_path / "pend.csv", length=L,
                period=pendulum_periods(PAPER, L, 0.001, np.random.default_rng(0)))
    out_yaml = tmp_path / "params.yaml"
    code, out, err = _run(capsys, "identify", "pendulum", "--data", data, "--json",
                          "-o", str(out_yaml), "--plot", str(tmp_path / "p.png"))
    assert code == 0, err
    res = json.loads(out)
    assert set(res) == {"inertia_kg_m2", "d0_m", "r2"}
    assert res["inertia_kg_m2"] == pytest.approx(23.5e-3, rel=0.02)
    v = load_vehicle(out_yaml)
    assert v.ixx_kg_m2 == v.iyy_kg_m2 == pytest.approx(res["inertia_kg_m2"], rel=1e-5)
    assert v.izz_kg_m2 == 36.2e-3 and v.mass_kg == 1.789  # the rest is the base file's
    text = out_yaml.read_text()
    assert text.count("identified: bench identify pendulum --data") == 2
    assert "# I_zz, bifilar pendulum fit, Fig. 12" in text  # other comments kept
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_bifilar_needs_spacing_and_uses_base_mass(tmp_path, capsys):
    L = np.linspace(0.3, 1.0, 6)
    T = 2 * np.pi * np.sqrt(0.05 * (L + 0.02) / (2.0 * 9.81 * 0.2 ** 2))
    data = write_csv(tmp_path / "bif.csv", dh=L, T=T)
    base = tmp_path / "base.yaml"
    base.write_text("mass_kg: 2.0\n")
    code, out, err = _run(capsys, "identify", "bifilar", "--data", data, "--length", "dh",
                          "--period", "T", "--spacing", "0.4", "--base", str(base), "--json",
                          "-o", str(tmp_path / "o.yaml"))
    assert code == 0, err
    res = json.loads(out)
    assert set(res) == {"inertia_kg_m2", "h0_m", "r2"}
    assert res["inertia_kg_m2"] == pytest.approx(0.05, rel=1e-6)
    assert res["h0_m"] == pytest.approx(0.02, rel=1e-6)
    v = load_vehicle(tmp_path / "o.yaml")
    assert v.mass_kg == 2.0 and v.izz_kg_m2 == pytest.approx(0.05, rel=1e-5)
    assert "izz_kg_m2: 0.05  # identified" in (tmp_path / "o.yaml").read_text()  # appended key
    code, _, err = _run(capsys, "identify", "bifilar", "--data", data)
    assert code == 2 and "--spacing" in err


def test_thrust_and_drag_json(tmp_path, capsys):
    c = np.linspace(0.3, 0.9, 13)
    w, f = stand_points(PAPER, c, rng=np.random.default_rng(1))
    data = write_csv(tmp_path / "stand.csv", command=c, speed=w, thrust=f, torque=f * 0.0147)
    code, out, err = _run(capsys, "identify", "thrust", "--data", data, "--json",
                          "-o", str(tmp_path / "t.yaml"), "--plot", str(tmp_path / "t.png"))
    assert code == 0, err
    res = json.loads(out)
    assert set(res) == {"k_t", "b_t", "b_omega", "consistency_percent", "r2"}
    assert (tmp_path / "t.png").stat().st_size > 1000
    v = load_vehicle(tmp_path / "t.yaml")
    assert v.thrust_coeff == pytest.approx(res["k_t"], rel=1e-5)
    assert v.thrust_gain_n == pytest.approx(res["b_t"], rel=1e-5)
    assert v.speed_gain_rad_s == pytest.approx(res["b_omega"], rel=1e-5)
    code, out, err = _run(capsys, "identify", "drag", "--data", data, "--json")
    assert code == 0, err
    assert set(json.loads(out)) == {"k_d", "b_d", "b_omega", "consistency_percent", "r2"}


def test_period_json(tmp_path, capsys):
    t = np.arange(2000) * 0.01
    data = write_csv(tmp_path / "imu.csv", time=t, roll=0.1 * np.sin(2 * np.pi * t / 0.9))
    code, out, err = _run(capsys, "identify", "period", "--data", data, "--angle", "roll", "--json")
    assert code == 0, err
    assert json.loads(out)["period_s"] == pytest.approx(0.9, abs=1e-3)
    assert list(json.loads(out)) == ["period_s"]


def test_motor_with_validation_json(tmp_path, capsys):
    rng = np.random.default_rng(2)
    t = np.arange(20001) * 1e-3
    u = chirp(t, 0.5, 0.1, 10, 20)
    uv = chirp(t, 0.49, 0.0725, 10, 20, square=True)
    y = lag_record(u, 1e-3, gain=8.0, cutoff=20.0, y0=4.0, sigma=0.1, rng=rng)
    yv = lag_record(uv, 1e-3, gain=8.0, cutoff=20.0, y0=3.9, sigma=0.1, rng=rng)
    data = write_csv(tmp_path / "chirp.csv", time=t, m_cmd=u, thrust=y)
    val = write_csv(tmp_path / "square.csv", time=t, m_cmd=uv, thrust=yv)
    code, out, err = _run(capsys, "identify", "motor", "--data", data, "--validate", val, "--json",
                          "-o", str(tmp_path / "m.yaml"), "--plot", str(tmp_path / "m.png"))
    assert code == 0, err
    res = json.loads(out)
    assert set(res) == {"cutoff_rad_s", "gain", "r2", "fit_percent", "r2_validation",
                        "fit_percent_validation"}
    assert res["cutoff_rad_s"] == pytest.approx(20.0, rel=0.03)
    assert res["fit_percent_validation"] > 50
    v = load_vehicle(tmp_path / "m.yaml")
    assert v.motor_cutoff_rad_s == pytest.approx(res["cutoff_rad_s"], rel=1e-5)
    assert v.thrust_gain_n == pytest.approx(res["gain"], rel=1e-5)
    assert (tmp_path / "m.png").stat().st_size > 1000
    # a torque record writes b_d instead (eq. 27: same cut-off as the thrust)
    code, out, err = _run(capsys, "identify", "motor", "--data", data, "--quantity", "torque",
                          "--params", str(tmp_path / "q.yaml"))
    assert code == 0 and out == "", err
    q = load_vehicle(tmp_path / "q.yaml")
    assert q.drag_gain_nm == pytest.approx(res["gain"], rel=1e-5) and q.thrust_gain_n == 9.134
    assert "cutoff_rad_s" in err  # the human summary goes to stderr


def test_delay_json_and_axis(tmp_path, capsys):
    t = np.arange(3000) * 1e-3
    u, y = delayed_step(t, t_step=1.0, u0=0.5, du=0.1, gain=9.134, cutoff=15.36, delay=0.06,
                        sigma=0.03, rng=np.random.default_rng(3))
    data = write_csv(tmp_path / "step.csv", time=t, cmd=u, thrust=y)
    code, _, err = _run(capsys, "identify", "delay", "--data", data, "--input", "cmd", "--output",
                        "thrust", "-o", str(tmp_path / "d.yaml"))
    assert code == 2 and "--axis" in err
    code, out, err = _run(capsys, "identify", "delay", "--data", data, "--input", "cmd", "--output",
                          "thrust", "--axis", "yaw", "--json", "-o", str(tmp_path / "d.yaml"))
    assert code == 0, err
    res = json.loads(out)
    assert list(res) == ["delay_s"] and res["delay_s"] == pytest.approx(0.06, abs=0.005)
    v = load_vehicle(tmp_path / "d.yaml")
    assert v.delay_s.yaw == pytest.approx(res["delay_s"], rel=1e-5)
    assert v.delay_s.roll == 0.06 and v.delay_s.altitude == 0.0


@pytest.mark.parametrize("rows, args, match", [
    ("length,period\n0.025,0.7\n0.05,0.72\n", ["pendulum"], "at least 3 points, got 2"),
    ("length,period\n0.025,0.7\n0.05,nan\n0.075,0.74\n", ["pendulum"], "non-finite"),
    ("length,period\n0.025,0.7\n0.05,0.72\n0.075,0.74\n", ["pendulum", "--period", "T"],
     "no signal 'T'"),
    ("command,speed,thrust\n0.5,300,2\n0.5,301,2\n0.5,299,2\n", ["thrust"], "constant"),
    ("".join(["time,m_cmd,thrust\n"] + [f"{k * 0.001},0.5,{4 + 0.01 * (k % 3)}\n"
                                        for k in range(50)]), ["motor"], "constant"),
])
def test_bad_data_is_one_line_exit_2(tmp_path, capsys, rows, args, match):
    p = tmp_path / "bad.csv"
    p.write_text(rows)
    code, out, err = _run(capsys, "identify", *args, "--data", str(p))
    assert code == 2
    assert out == ""
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def test_excitewrite_csv(tmp_path, capsys):
    out = tmp_path / "exc.csv"
    code, _, err = _run(capsys, "excite", "square-chirp", "--duration", "5", "--rate", "200",
                        "-o", str(out))
    assert code == 0, err
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "time,m_cmd,m_star_cmd"
    assert data.shape == (1001, 3)
    # Table 2 validation defaults: 0.49 ± 0.0725
    assert set(np.round(data[1:, 1], 6)) == {round(0.49 - 0.0725, 6), round(0.49 + 0.0725, 6)}
    assert np.allclose(data[:, 2] ** 2, data[:, 1])
    code, _, err = _run(capsys, "excite", "chirp", "--mean", "0.98", "-o", str(out))
    assert code == 2 and "mean" in err


def test_excite_chirp_frequency_sweeps():
    from bench.sysid.excite import excitation

    e = excitation("chirp", duration=60.0, rate=1000.0)
    assert e.m_cmd[0] == pytest.approx(0.5)
    assert e.m_cmd.max() == pytest.approx(0.6, abs=1e-4) and e.m_cmd.min() == pytest.approx(0.4, abs=1e-4)
    # local frequency from zero crossings: about 1 Hz at 6 s, 9 Hz at 54 s (0 -> 10 Hz linear)
    s = np.signbit(e.m_cmd - 0.5)
    cross = e.time[1:][s[1:] != s[:-1]]
    for t_mid, f in ((6.0, 1.0), (54.0, 9.0)):
        near = cross[np.abs(cross - t_mid) < 1.0]
        assert 1 / (2 * np.mean(np.diff(near))) == pytest.approx(f, rel=0.05)


def test_excite_mcap(tmp_path, capsys):
    from mcap.reader import make_reader

    out = tmp_path / "exc.mcap"
    code, _, err = _run(capsys, "excite", "chirp", "--duration", "2", "--rate", "100", "-o", str(out))
    assert code == 0, err
    with open(out, "rb") as fh:
        msgs = [(ch.topic, json.loads(m.data), m.log_time)
                for _, ch, m in make_reader(fh).iter_messages()]
    assert len(msgs) == 201 and {m[0] for m in msgs} == {"/excite/command"}
    assert msgs[100][2] == 1_000_000_000 and msgs[0][1]["m_cmd"] == pytest.approx(0.5)
