"""A real mosquitto on a free loopback port for the twin tests (.ci/run installs mosquitto),
optionally with a password file and/or a TLS listener, and test certificates made with the
openssl command line.

Not a conftest.py: tests/test_golden.py imports the top-level `conftest` by name."""
from __future__ import annotations

import getpass
import shutil
import socket
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from cbtools.twin.transport import Address, free_port

MOSQUITTO = shutil.which("mosquitto") or next((p for p in ("/usr/sbin/mosquitto",) if Path(p).exists()), None)
MOSQUITTO_PASSWD = shutil.which("mosquitto_passwd") or next(
    (p for p in ("/usr/bin/mosquitto_passwd", "/usr/sbin/mosquitto_passwd") if Path(p).exists()), None)
OPENSSL = shutil.which("openssl")


class Mosquitto:
    """mosquitto -c CONF on 127.0.0.1:<free port>.

    users: {name: password} -> a password file (mosquitto_passwd -b -c) and allow_anonymous false.
    tls: a TestCerts -> cafile/certfile/keyfile on the listener (server cert ``server``);
    require_certificate: clients must present a certificate signed by the CA.
    """

    def __init__(self, tmp: Path, *, users: dict[str, str] | None = None, tls: TestCerts | None = None,
                 server: str = "server", require_certificate: bool = False) -> None:
        self.port = free_port()
        self.conf = tmp / f"mosquitto-{self.port}.conf"
        lines = [f"listener {self.port} 127.0.0.1", "set_tcp_nodelay true"]
        try:
            lines.insert(0, f"user {getpass.getuser()}")    # as root it would switch to 'mosquitto'
        except (KeyError, OSError):
            pass
        if users:
            pwfile = tmp / f"mosquitto-{self.port}.passwd"
            first = True
            for name, pw in users.items():
                subprocess.run([MOSQUITTO_PASSWD, "-b", *(["-c"] if first else []), str(pwfile), name, pw],
                               check=True, capture_output=True, timeout=30)
                first = False
            lines += ["allow_anonymous false", f"password_file {pwfile}"]
        else:
            lines.append("allow_anonymous true")
        if tls is not None:
            lines += [f"cafile {tls.ca}", f"certfile {tls.crt(server)}", f"keyfile {tls.key(server)}"]
            if require_certificate:
                lines.append("require_certificate true")
        self.conf.write_text("\n".join(lines) + "\n")
        self.log = tmp / f"mosquitto-{self.port}.log"
        self.proc = None
        self.addr = Address("127.0.0.1", self.port)
        self.url = f"{'mqtts' if tls is not None else 'mqtt'}://127.0.0.1:{self.port}"

    def start(self) -> None:
        with open(self.log, "ab") as log:
            self.proc = subprocess.Popen([MOSQUITTO, "-c", str(self.conf)], stdout=log, stderr=subprocess.STDOUT)
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end:
            if self.proc.poll() is not None:
                raise RuntimeError(f"mosquitto exited: {self.log.read_text()[-500:]}")
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close()
                return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError("mosquitto did not start")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(5)
            self.proc = None


def _openssl(*args: str, cwd: Path) -> None:
    r = subprocess.run([OPENSSL, *args], cwd=cwd, capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        raise RuntimeError(f"openssl {' '.join(args[:2])} failed: {r.stderr[-500:]}")


@dataclass
class TestCerts:
    """A CA and certificates it signed, in ``dir``: NAME.crt / NAME.key (EC P-256, PEM)."""

    __test__ = False                                 # not a pytest class
    dir: Path
    ca_name: str = "ca"

    @property
    def ca(self) -> Path:
        return self.dir / f"{self.ca_name}.crt"

    def crt(self, name: str) -> Path:
        return self.dir / f"{name}.crt"

    def key(self, name: str) -> Path:
        return self.dir / f"{name}.key"

    @classmethod
    def make_ca(cls, dir: Path, name: str = "ca") -> TestCerts:
        dir.mkdir(parents=True, exist_ok=True)
        _openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                 "-keyout", f"{name}.key", "-out", f"{name}.crt", "-days", "2", "-subj", f"/CN=cbtools test {name}",
                 "-addext", "basicConstraints=critical,CA:TRUE", "-addext", "keyUsage=critical,keyCertSign,cRLSign",
                 cwd=dir)
        return cls(dir, name)

    def issue(self, name: str, cn: str, *, san: str = "", client: bool = False) -> None:
        """NAME.crt/.key signed by this CA; san e.g. 'IP:127.0.0.1,DNS:localhost'."""
        _openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                 "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN={cn}", cwd=self.dir)
        ext = self.dir / f"{name}.ext"
        exts = ["basicConstraints=CA:FALSE", f"extendedKeyUsage={'clientAuth' if client else 'serverAuth'}"]
        if san:
            exts.append(f"subjectAltName={san}")
        ext.write_text("\n".join(exts) + "\n")
        _openssl("x509", "-req", "-in", f"{name}.csr", "-CA", self.ca.name, "-CAkey", f"{self.ca_name}.key",
                 "-CAcreateserial", "-out", f"{name}.crt", "-days", "2", "-extfile", ext.name, cwd=self.dir)


def make_test_certs(dir: Path) -> tuple[TestCerts, TestCerts]:
    """(ca, other_ca): ca signed ``server`` (127.0.0.1 / localhost), ``wrongname`` (other.invalid)
    and ``client``; other_ca signed nothing the broker uses (a wrong --ca-file)."""
    ca = TestCerts.make_ca(dir, "ca")
    ca.issue("server", "127.0.0.1", san="IP:127.0.0.1,DNS:localhost")
    ca.issue("wrongname", "other.invalid", san="DNS:other.invalid")
    ca.issue("client", "cbtools-client", client=True)
    other = TestCerts.make_ca(dir, "other_ca")
    return ca, other
