"""The farm broker's configuration as the repository ships it (farm/mosquitto/): a real Mosquitto
runs orchard.conf (its /etc paths pointed at a temp dir, its port at a free one), speaks TLS only,
wants a password, and orchard.acl lets a sprayer write its own topics only."""
import queue

import paho.mqtt.client as mqtt
import pytest

from farm_helpers import shipped_broker

USERS = {"ingest": "ingest-pw", "s1": "s1-pw", "s2": "s2-pw"}


@pytest.fixture
def broker(tmp_path):
    with shipped_broker(tmp_path, USERS) as m_cert:
        yield m_cert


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
