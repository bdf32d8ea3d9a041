"""``--scheduler`` over TLS with certificates, and malformed addresses refused.

What it guards against: no TLS (``tls://`` once failed with "TLS expects a ssl_context"), bad
addresses gave ValueError tracebacks (exit 1), and ``--scheduler ""`` quietly ran locally.  The TLS
tests start a real Dask scheduler and worker that require certificates the test generates with the
``openssl`` CLI.
"""

import shutil
import subprocess
from pathlib import Path

import pytest
from cluster_support import dask_cluster_at

from bench.cases.scheduler import Scheduler, scheduler
from bench.cli import main
from bench.errors import ConfigError


@pytest.mark.parametrize("address, message", [
    ("", "expected an address like tcp://HOST:PORT"),
    ("   ", "expected an address like tcp://HOST:PORT"),
    ("localhost", "expected an address like tcp://HOST:PORT"),
    ("tcp://", "expected an address like tcp://HOST:PORT"),
    ("tcp://127.0.0.1:99999", "expected a port 1..65535"),
    ("udp://127.0.0.1:8786", "expected a tcp:// or tls:// address"),
    ("tcp://a b:1", "expected an address like"),
    ("tls://127.0.0.1:8786", "a tls:// scheduler needs --tls-ca, --tls-cert, --tls-key"),
])
def test_malformed_scheduler_is_one_line_exit_2(mini_suite, capsys, address, message):
    assert main(["regress", str(mini_suite), "--scheduler", address, "--no-record", "--html", ""]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err, err
    assert not (mini_suite / "logs").exists()  # nothing ran locally instead


def test_tls_files_with_a_tcp_address_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="need a tls:// address"):
        scheduler("tcp://127.0.0.1:8786", tls_ca="ca.pem")


def test_sweep_refuses_an_empty_scheduler(mini_suite, capsys):
    assert main(["sweep", str(mini_suite / "roll_lqg.yaml"), "--samples", "2", "--scheduler", ""]) == 2
    assert "expected an address like" in capsys.readouterr().err


def _openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


def _make_ca(d: Path, name: str):
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", f"/CN={name}",
             "-keyout", f"{name}-key.pem", "-out", f"{name}.pem", cwd=d)


def _make_cert(d: Path, name: str, ca: str):
    (d / "san.cnf").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN={name}", "-keyout",
             f"{name}-key.pem", "-out", f"{name}.csr", cwd=d)
    _openssl("x509", "-req", "-in", f"{name}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}-key.pem",
             "-CAcreateserial", "-days", "2", "-extfile", "san.cnf", "-out", f"{name}.pem", cwd=d)


@pytest.fixture
def tls_cluster(tmp_path):
    """A Dask scheduler and worker that accept only TLS with certificates signed by our CA."""
    if shutil.which("openssl") is None:
        pytest.skip("the openssl CLI is needed to generate the test certificates")
    d = tmp_path / "pki"
    d.mkdir()
    _make_ca(d, "ca")
    _make_cert(d, "node", "ca")
    _make_cert(d, "client", "ca")
    _make_ca(d, "rogue_ca")
    _make_cert(d, "rogue", "rogue_ca")
    tls = ["--tls-ca-file", str(d / "ca.pem"), "--tls-cert", str(d / "node.pem"), "--tls-key",
           str(d / "node-key.pem")]
    files = {"ca": d / "ca.pem", "cert": d / "client.pem", "key": d / "client-key.pem"}
    security = Scheduler("tls://x:1", *(str(files[k]) for k in ("ca", "cert", "key"))).security
    with dask_cluster_at(tmp_path, nworkers=1, tls=tls, security=security,
                         worker_cwd=tmp_path) as addr:
        yield addr, files, d


def _tls_args(files):
    return ["--tls-ca", str(files["ca"]), "--tls-cert", str(files["cert"]), "--tls-key", str(files["key"])]


@pytest.mark.slow
def test_regression_runs_on_a_tls_scheduler_with_certificates(mini_suite, tls_cluster, capsys):
    addr, files, pki = tls_cluster
    code = main(["regress", str(mini_suite), "--scheduler", addr, *_tls_args(files), "--no-record",
                 "--html", "", "--json"])
    out = capsys.readouterr()
    import json

    # the same verdicts as a local run: the LQG passes, the Table 6 PID fails its specs (exit 1)
    assert [r["verdict"] for r in json.loads(out.out)["results"]] == ["pass", "fail"], out.err
    assert code == 1
    # a certificate from another CA is turned away, in one line
    rogue = {"ca": pki / "ca.pem", "cert": pki / "rogue.pem", "key": pki / "rogue-key.pem"}
    assert main(["regress", str(mini_suite), "--scheduler", addr, *_tls_args(rogue), "--no-record",
                 "--html", ""]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"bench: error: --scheduler {addr}: cannot connect"), err
    # and plain tcp to the TLS scheduler does not reach it either
    assert main(["regress", str(mini_suite), "--scheduler", addr.replace("tls", "tcp"),
                 "--no-record", "--html", ""]) == 2
    assert "cannot connect" in capsys.readouterr().err
