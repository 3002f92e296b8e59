"""twin run against a real mosquitto that wants a password, TLS, or a client certificate.

The password never shows: not in the log's bytes (provenance holds mqtt://user:***@...),
not on stderr, not in the error that a wrong one gets."""
import time
from pathlib import Path

import pytest

from cbtools.log import LogReader
from cbtools.twin import constants as C

from twin_brokers import MOSQUITTO, MOSQUITTO_PASSWD, OPENSSL, Mosquitto, make_test_certs

PASSWORD = "Pw-9f3k2!x"          # distinctive: grep for it in bytes
USER = "alice"
RUN = ("--duration", "1", "--rate", "50", "--codec", "lossless")


def _need(*tools):
    missing = [name for name, path in tools if path is None]
    if missing:
        pytest.skip(f"{' and '.join(missing)} not installed (apt-get install mosquitto openssl; .ci/run does)")


@pytest.fixture
def auth_broker(tmp_path):
    _need(("mosquitto", MOSQUITTO), ("mosquitto_passwd", MOSQUITTO_PASSWD))
    m = Mosquitto(tmp_path, users={USER: PASSWORD})
    m.start()
    yield m
    m.stop()


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    _need(("mosquitto", MOSQUITTO), ("openssl", OPENSSL))
    return make_test_certs(tmp_path_factory.mktemp("certs"))


@pytest.fixture
def broker_factory(tmp_path):
    started = []

    def start(**kw):
        m = Mosquitto(tmp_path, **kw)
        m.start()
        started.append(m)
        return m

    yield start
    for m in started:
        m.stop()


def _secret_free(r, out: Path | None, *secrets: str) -> None:
    for s in secrets:
        assert s not in r.stderr and s not in r.stdout
        if out is not None and out.exists():
            assert s.encode() not in out.read_bytes()


def _one_sentence_exit_2(r, *needles):
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _recorded(out: Path) -> dict:
    with LogReader(out) as rd:
        counts = {c.topic: c.count for c in rd.channels()}
        prov = rd.provenance()["params"]
    assert counts.get(C.TOPIC_VIRTUAL) == 50 and counts.get(C.TOPIC_PHYSICAL, 0) > 10
    return prov


# -- user name and password --------------------------------------------------------------------
def test_password_in_url_connects_records_and_is_never_stored(cli, auth_broker, tmp_path):
    out = tmp_path / "run.mcap"
    url = f"mqtt://{USER}:{PASSWORD.replace('!', '%21')}@127.0.0.1:{auth_broker.port}"
    r = cli("twin", "run", "-o", out, "--broker", url, *RUN)
    assert r.returncode == 0, r.stderr
    prov = _recorded(out)
    assert prov["broker"] == f"mqtt://{USER}:***@127.0.0.1:{auth_broker.port}"
    _secret_free(r, out, PASSWORD, PASSWORD.replace("!", "%21"))


def test_wrong_password_exits_2_in_one_sentence_without_it(cli, auth_broker, tmp_path):
    wrong = "Wr0ng-pass-77"
    t0 = time.monotonic()
    r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker",
            f"mqtt://{USER}:{wrong}@127.0.0.1:{auth_broker.port}", *RUN)
    assert time.monotonic() - t0 < 30
    line = _one_sentence_exit_2(r, f"mqtt://127.0.0.1:{auth_broker.port}", "refused the login", USER)
    assert wrong not in line and PASSWORD not in line
    assert not list(tmp_path.glob("x.mcap*"))


def test_no_credentials_on_a_password_broker_says_what_it_needs(cli, auth_broker, tmp_path):
    r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker", auth_broker.url, *RUN,
            env={C.ENV_USERNAME: "", C.ENV_PASSWORD: ""})
    _one_sentence_exit_2(r, auth_broker.url, "user name and password")


def test_credentials_from_the_environment(cli, auth_broker, tmp_path):
    out = tmp_path / "run.mcap"
    r = cli("twin", "run", "-o", out, "--broker", auth_broker.url, *RUN,
            env={C.ENV_USERNAME: USER, C.ENV_PASSWORD: PASSWORD})
    assert r.returncode == 0, r.stderr
    prov = _recorded(out)
    assert prov["broker"] == auth_broker.url and prov["username"] == ""
    _secret_free(r, out, PASSWORD)


def test_credentials_from_a_password_file(cli, auth_broker, tmp_path):
    pw = tmp_path / "mqtt.pw"
    pw.write_text(PASSWORD + "\n")
    out = tmp_path / "run.mcap"
    r = cli("twin", "run", "-o", out, "--broker", auth_broker.url, "--username", USER,
            "--password-file", pw, *RUN, env={C.ENV_PASSWORD: "not-this-one"})
    assert r.returncode == 0, r.stderr                      # the file wins over the environment
    prov = _recorded(out)
    assert prov["password_file"] == str(pw) and prov["username"] == USER
    _secret_free(r, out, PASSWORD)


def test_a_missing_password_file_is_named(cli, auth_broker, tmp_path):
    r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker", auth_broker.url, "--username", USER,
            "--password-file", tmp_path / "nope.pw", *RUN)
    _one_sentence_exit_2(r, "password_file", "nope.pw")


# -- TLS ---------------------------------------------------------------------------------------
def test_tls_with_a_ca_file_records(cli, certs, broker_factory, tmp_path):
    ca, _ = certs
    m = broker_factory(tls=ca)
    out = tmp_path / "run.mcap"
    r = cli("twin", "run", "-o", out, "--broker", m.url, "--ca-file", ca.ca, *RUN)
    assert r.returncode == 0, r.stderr
    assert _recorded(out)["broker"] == m.url


def test_tls_with_the_wrong_ca_exits_2(cli, certs, broker_factory, tmp_path):
    ca, other = certs
    m = broker_factory(tls=ca)
    r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker", m.url, "--ca-file", other.ca, *RUN)
    _one_sentence_exit_2(r, m.url, "TLS", "certificate")


def test_tls_hostname_mismatch_exits_2(cli, certs, broker_factory, tmp_path):
    ca, _ = certs
    m = broker_factory(tls=ca, server="wrongname")          # certificate for other.invalid
    r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker", m.url, "--ca-file", ca.ca, *RUN)
    _one_sentence_exit_2(r, m.url, "mismatch")


def test_plain_mqtt_to_a_tls_listener_exits_2(cli, certs, broker_factory, tmp_path):
    ca, _ = certs
    m = broker_factory(tls=ca)
    r = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker", f"mqtt://127.0.0.1:{m.port}", *RUN)
    _one_sentence_exit_2(r, f"mqtt://127.0.0.1:{m.port}", "mqtts://")


def test_client_certificate_and_password_over_tls(cli, certs, broker_factory, tmp_path):
    ca, _ = certs
    m = broker_factory(tls=ca, require_certificate=True, users={USER: PASSWORD})
    no_cert = cli("twin", "run", "-o", tmp_path / "x.mcap", "--broker", m.url, "--ca-file", ca.ca, *RUN,
                  env={C.ENV_USERNAME: USER, C.ENV_PASSWORD: PASSWORD})
    _one_sentence_exit_2(no_cert, m.url, "client certificate")
    _secret_free(no_cert, None, PASSWORD)
    out = tmp_path / "run.mcap"
    r = cli("twin", "run", "-o", out, "--broker", m.url, "--ca-file", ca.ca, "--cert-file", ca.crt("client"),
            "--key-file", ca.key("client"), *RUN, env={C.ENV_USERNAME: USER, C.ENV_PASSWORD: PASSWORD})
    assert r.returncode == 0, r.stderr
    prov = _recorded(out)
    assert prov["cert_file"] == str(ca.crt("client"))
    _secret_free(r, out, PASSWORD)
