"""The broker's URL and log-in (gateway/farmlink/broker.py), against a real Mosquitto with a password
file and a TLS listener."""
import queue

import paho.mqtt.client as mqtt
import pytest

from farm.services import Mosquitto, ServiceUnavailable
from farm_fixtures import service_unavailable
from gateway.farmlink.broker import Broker, log_in, parse_broker, password
from gateway.tls import self_signed

ENV = "TEST_FARM_PASSWORD"


def test_urls():
    assert parse_broker("mqtt://127.0.0.1:1884") == Broker("127.0.0.1", 1884)
    assert parse_broker("mqtt://farm.example") == Broker("farm.example", 1883)
    assert parse_broker("mqtts://sprayer-07@farm.example") == Broker("farm.example", 8883, True, "sprayer-07")
    assert parse_broker("mqtts://a%40b@h:9").username == "a@b"
    assert Broker("h", 8883, True, "u").url == "mqtts://u@h:8883"


@pytest.mark.parametrize("url, says", [
    ("http://h:1883", "mqtt://[NAME@]HOST[:PORT]"),
    ("mqtt://:1883", "mqtt://[NAME@]HOST[:PORT]"),
    ("mqtt://h:99999", "not a number"),
    ("mqtt://u:secret@h", "no password in the URL"),
    ("mqtt://h/topic", "no path"),
    ("mqtt://h?x=1", "no path"),
])
def test_bad_urls_name_the_option_and_the_fault(url, says):
    with pytest.raises(ValueError) as e:
        parse_broker(url, "--farm")
    assert str(e.value).startswith(f"--farm {url!r}") and says in str(e.value)


def _connect(broker: Broker, ca=None) -> int | str:
    """The broker's CONNACK reason code (0: accepted), or the error the client raised."""
    got: queue.Queue = queue.Queue()
    c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="t-login", protocol=mqtt.MQTTv5)
    c.on_connect = lambda _c, _u, _f, reason, _p: got.put(reason.value)
    log_in(c, broker, ENV, ca)
    try:
        c.connect(broker.host, broker.port, 5)
    except OSError as exc:                        # a TLS handshake refused
        return type(exc).__name__
    c.loop_start()
    try:
        return got.get(timeout=10)
    finally:
        c.disconnect()
        c.loop_stop()


@pytest.fixture
def secured(tmp_path):
    cert, key = self_signed(tmp_path / "tls", ["127.0.0.1"])
    try:
        broker = Mosquitto(users={"sprayer-07": "right horse battery"}, tls=(cert, key))
    except ServiceUnavailable as e:
        service_unavailable(e)
    with broker:
        yield broker, cert


def test_a_user_logs_in_over_tls_with_the_password_from_the_environment(secured, monkeypatch):
    server, cert = secured
    broker = parse_broker(f"mqtts://sprayer-07@127.0.0.1:{server.port}")
    monkeypatch.setenv(ENV, "right horse battery")
    assert _connect(broker, cert) == 0
    monkeypatch.setenv(ENV, "wrong")
    assert _connect(broker, cert) == 135                      # MQTT 5: not authorized
    assert _connect(Broker("127.0.0.1", server.port, True), cert) == 135     # anonymous
    monkeypatch.delenv(ENV)
    with pytest.raises(ValueError, match=f"needs its password in \\${ENV}"):
        _connect(broker, cert)


def test_an_unknown_certificate_is_refused(secured, tmp_path, monkeypatch):
    server, _ = secured
    other, _ = self_signed(tmp_path / "other", ["127.0.0.1"])
    monkeypatch.setenv(ENV, "right horse battery")
    assert _connect(parse_broker(f"mqtts://sprayer-07@127.0.0.1:{server.port}"), other) == "SSLCertVerificationError"


def test_a_ca_file_for_a_plain_broker_is_an_error(tmp_path):
    cert, _ = self_signed(tmp_path, ["127.0.0.1"])
    c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="t", protocol=mqtt.MQTTv5)
    with pytest.raises(ValueError, match="mqtts:// only"):
        log_in(c, Broker("127.0.0.1", 1883), ENV, cert)


def test_a_missing_ca_file_is_named_before_any_connection(tmp_path):
    with pytest.raises(ValueError, match=r"CA file .*nowhere\.pem: not found"):
        password(Broker("127.0.0.1", 8883, True), ENV, tmp_path / "nowhere.pem")
