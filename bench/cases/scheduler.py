"""Where regression and sweep tasks run when they scale out: a Dask scheduler, optionally over TLS.

``--scheduler ADDRESS`` is ``tcp://HOST:PORT``, ``tls://HOST:PORT`` or ``HOST:PORT`` (tcp).
``tls://`` needs ``--tls-ca``, ``--tls-cert`` and ``--tls-key`` (PEM files): the client checks the
scheduler's certificate against the CA and proves itself with its own certificate (mutual TLS,
Dask's :class:`distributed.security.Security` with encryption required), so only holders of a
certificate signed by that CA can submit work::

    bench regress testcases/ --scheduler tls://10.0.0.5:8786 \\
        --tls-ca ca.pem --tls-cert client.pem --tls-key client-key.pem

Decisions
---------
* A malformed or empty address is an error, never a silent local run (``--scheduler ""`` runs
  nothing).
* TLS options with a ``tcp://`` address are refused rather than ignored (the user asked for
  encryption and would not get it).
* What a worker trusts: a Dask worker runs whatever its scheduler sends, so the scheduler's
  address must be reachable only by people allowed to run code on the workers (TLS with client
  certificates, or a private network).  Bench's own tasks carry the client's plant trust
  (:mod:`bench.blocks.trust`) and the worker checks every plant against it; the worker reads
  case, controller and FMU files by the paths the client sends, so both must see the same files.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from bench.errors import ConfigError

_ADDRESS = re.compile(r"^(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+)"
                      r":(?P<port>[0-9]{1,5})$")


@dataclass(frozen=True)
class Scheduler:
    """A validated scheduler address and the TLS files to reach it (``None`` for tcp)."""

    address: str
    tls_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None

    @property
    def security(self):
        """The :class:`distributed.security.Security` to connect with (``None`` for tcp)."""
        if self.tls_ca is None:
            return None
        from distributed.security import Security

        return Security(tls_ca_file=self.tls_ca, tls_client_cert=self.tls_cert,
                        tls_client_key=self.tls_key, require_encryption=True)

    def client(self, timeout: str = "10s"):
        """A connected :class:`distributed.Client` (one line on failure)."""
        from distributed import Client

        try:
            return Client(self.address, security=self.security, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            detail = " ".join(str(exc).split())[:200] or type(exc).__name__
            raise ConfigError(f"--scheduler {self.address}: cannot connect: {detail}") from None


def scheduler(address: str, *, tls_ca=None, tls_cert=None, tls_key=None) -> Scheduler:
    """Validate ``--scheduler`` and its TLS files (see the module docstring).

    Raises
    ------
    ConfigError
        Empty or malformed address, an unknown scheme, a port outside 1..65535, ``tls://``
        without all three files (or files with ``tcp://``), or a file that does not exist.
    """
    shown = address if len(address) <= 80 else address[:77] + "..."
    m = _ADDRESS.match(address.strip())
    if not m:
        raise ConfigError(f"--scheduler: expected an address like tcp://HOST:PORT or "
                          f"tls://HOST:PORT, got {shown!r}")
    scheme = m["scheme"] or "tcp"
    if scheme not in ("tcp", "tls"):
        raise ConfigError(f"--scheduler: expected a tcp:// or tls:// address, got {shown!r}")
    if not 1 <= int(m["port"]) <= 65535:
        raise ConfigError(f"--scheduler: expected a port 1..65535, got {m['port']} in {shown!r}")
    files = {"--tls-ca": tls_ca, "--tls-cert": tls_cert, "--tls-key": tls_key}
    given = {k: v for k, v in files.items() if v}
    if scheme == "tcp" and given:
        raise ConfigError(f"--scheduler {shown}: {', '.join(given)} need a tls:// address "
                          f"(tcp:// is not encrypted)")
    if scheme == "tls":
        missing = [k for k in files if k not in given]
        if missing:
            raise ConfigError(f"--scheduler {shown}: a tls:// scheduler needs "
                              f"{', '.join(missing)} (PEM files)")
        for k, v in given.items():
            if not Path(v).is_file():
                raise ConfigError(f"{k} {v}: file not found")
    address = f"{scheme}://{m['host']}:{m['port']}"
    if scheme == "tcp":
        return Scheduler(address)
    return Scheduler(address, str(Path(tls_ca).resolve()), str(Path(tls_cert).resolve()),
                     str(Path(tls_key).resolve()))


def scheduler_options(f):
    """The ``--scheduler`` and ``--tls-*`` click options (``bench regress``, ``bench sweep``)."""
    import click

    for opt in reversed([
            click.option("--scheduler", help="Address of a running Dask scheduler: "
                         "tcp://HOST:PORT or tls://HOST:PORT (with the --tls-* files)."),
            click.option("--tls-ca", type=click.Path(dir_okay=False),
                         help="CA certificate (PEM) the scheduler's certificate must be signed by."),
            click.option("--tls-cert", type=click.Path(dir_okay=False),
                         help="This client's certificate (PEM)."),
            click.option("--tls-key", type=click.Path(dir_okay=False),
                         help="This client's private key (PEM).")]):
        f = opt(f)
    return f


def from_options(address, tls_ca, tls_cert, tls_key) -> Scheduler | None:
    """The :class:`Scheduler` of the CLI options, ``None`` when ``--scheduler`` was not given."""
    if address is None:
        if tls_ca or tls_cert or tls_key:
            raise ConfigError("--tls-ca/--tls-cert/--tls-key need --scheduler tls://HOST:PORT")
        return None
    return scheduler(address, tls_ca=tls_ca, tls_cert=tls_cert, tls_key=tls_key)
