"""The farm broker's configuration as the repository ships it (farm/mosquitto/): a real Mosquitto
runs orchard.conf (its /etc paths pointed at a temp dir, its port at a free one), speaks TLS only,
wants a password, and orchard.acl lets a sprayer write its own topics only."""
import queue
import re
from pathlib import Path

import paho.mqtt.client as mqtt
import pytest

from farm.services import Mosquitto, ServiceUnavailable
from farm_fixtures import service_unavailable
from gateway.tls import self_signed

CONF_DIR = Path(__file__).resolve().parents[2] / "farm" / "mosquitto"
USERS = {"ingest": "ingest-pw", "s1": "s1-pw", "s2": "s2-pw"}


@pytest.fixture
def broker(tmp_path):
    cert, key = self_signed(tmp_path / "tls", ["127.0.0.1"])
    try:
        m = Mosquitto(users=USERS, tls=(cert, key), acl=CONF_DIR / "orchard.acl")
    except ServiceUnavailable as e:
        service_unavailable(e)
    # the shipped file, with the paths to what Mosquitto() made in its own dir
    made = {"certfile": m.dir / cert.name, "keyfile": m.dir / key.name, "password_file": m.dir / "passwd",
            "acl_file": m.dir / "orchard.acl"}
    conf = (CONF_DIR / "orchard.conf").read_text()
    assert set(re.findall(r"^(certfile|keyfile|password_file|acl_file) /etc/mosquitto/", conf, re.M)) == set(made)
    for key_name, path in made.items():
        conf = re.sub(rf"^{key_name} .*$", f"{key_name} {path}", conf, flags=re.M)
    conf = re.sub(r"^listener 8883$", f"listener {m.port} 127.0.0.1", conf, flags=re.M)
    m.config.write_text(conf + f"persistence true\npersistence_location {m.dir}/\nlog_dest file {m.log}\n")
    with m:
        yield m, cert


def _client(broker, cert, user, password=None, tls=True):
    got: queue.Queue = queue.Queue()
    connected: queue.Queue = queue.Queue()
    c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=f"t-{user}", protocol=mqtt.MQTTv5)
    c.username_pw_set(user, USERS.get(user) if password is None else password)
    if tls:
        c.tls_set(ca_certs=str(cert))
    c.on_connect = lambda _c, _u, _f, reason, _p: connected.put(reason.value)
    c.on_message = lambda _c, _u, msg: got.put((msg.topic, msg.payload))
    c.connect("127.0.0.1", broker.port, 10)
    c.loop_start()
    try:
        return c, connected.get(timeout=5), got
    except queue.Empty:
        _stop(c)
        raise


def _stop(c):
    c.disconnect()
    c.loop_stop()


def test_a_sprayer_writes_its_own_topics_and_not_anothers(broker):
    m, cert = broker
    ingest, rc, got = _client(m, cert, "ingest")
    assert rc == 0
    subscribed: queue.Queue = queue.Queue()
    ingest.on_subscribe = lambda _c, _u, _mid, codes, _p: subscribed.put([c.value for c in codes])
    ingest.subscribe("orchard/v1/+/+", qos=1)
    assert subscribed.get(timeout=5) == [1]          # granted QoS 1
    s1, rc, _ = _client(m, cert, "s1")
    assert rc == 0
    ok = s1.publish("orchard/v1/s1/flow", b"own", qos=1)
    ok.wait_for_publish(5)
    assert got.get(timeout=5) == ("orchard/v1/s1/flow", b"own")
    forged = s1.publish("orchard/v1/s2/flow", b"forged", qos=1)
    forged.wait_for_publish(5)                       # acknowledged as MQTT 5 asks, but not delivered
    ok2 = s1.publish("orchard/v1/s1/flow", b"own again", qos=1)
    ok2.wait_for_publish(5)
    assert got.get(timeout=5) == ("orchard/v1/s1/flow", b"own again")
    assert got.empty()
    _stop(s1)
    _stop(ingest)


def test_a_wrong_password_and_plain_tcp_are_refused(broker):
    m, cert = broker
    c, rc, _ = _client(m, cert, "s1", password="guess")
    assert rc == 135                                 # not authorized
    _stop(c)
    with pytest.raises(queue.Empty):                 # plain MQTT on the TLS port: no CONNACK, ever
        _client(m, cert, "s1", tls=False)
