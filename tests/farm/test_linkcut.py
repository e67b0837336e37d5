"""farm/linkcut.py: the cuttable farm link forwards both ways, drops every connection on a cut,
refuses new ones for the cut's length and lets them through again; an MQTT client through it
loses its connection and gets it back."""
import socket
import socketserver
import threading
import time

import paho.mqtt.client as mqtt
import pytest

from farm.linkcut import LinkCut
from waiting import wait_until


class _Echo(socketserver.BaseRequestHandler):
    def handle(self):
        while data := self.request.recv(4096):
            self.request.sendall(data)


@pytest.fixture
def echo():
    server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), _Echo)
    server.daemon_threads = True
    t = threading.Thread(target=server.serve_forever, daemon=True)
    t.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


def _connect(link: LinkCut) -> socket.socket:
    s = socket.create_connection((link.host, link.port), timeout=2)
    return s


def _closed(s: socket.socket) -> bool:
    """True when the peer closed or reset the connection (recv returns nothing or fails)."""
    try:
        return s.recv(1) == b""
    except (ConnectionResetError, BrokenPipeError):
        return True


def test_bytes_pass_both_ways(echo):
    with LinkCut("127.0.0.1", echo) as link:
        assert link.port != echo and link.port > 0
        with _connect(link) as s:
            s.sendall(b"hello farm")
            assert s.recv(100) == b"hello farm"
        wait_until(lambda: link.counts.bytes_down == 10, 2, "the reply counted")
        assert (link.counts.accepted, link.counts.bytes_up) == (1, 10)


def test_a_cut_drops_connections_refuses_new_ones_then_lets_them_through(echo):
    with LinkCut("127.0.0.1", echo) as link:
        a, b = _connect(link), _connect(link)
        for s in (a, b):
            s.sendall(b"x")
            assert s.recv(1) == b"x"
        link.cut(0.6)
        assert link.is_cut
        assert _closed(a) and _closed(b)
        assert link.counts.cut == 4  # both sides of both connections
        with _connect(link) as c:
            assert _closed(c), "a new connection got through a cut link"
        assert link.counts.refused == 1
        wait_until(lambda: not link.is_cut, 2, "the link back")
        assert link.returned_at is not None and abs(link.returned_at - time.time()) < 2
        with _connect(link) as d:
            d.sendall(b"back")
            assert d.recv(10) == b"back"


def test_cut_until_restore(echo):
    with LinkCut("127.0.0.1", echo) as link:
        link.cut()
        time.sleep(0.3)
        with _connect(link) as s:
            assert _closed(s)
        link.restore()
        with _connect(link) as s:
            s.sendall(b"y")
            assert s.recv(1) == b"y"


def test_target_down_is_a_refused_connection_not_a_crash():
    with socket.socket() as spare:
        spare.bind(("127.0.0.1", 0))
        dead_port = spare.getsockname()[1]
    with LinkCut("127.0.0.1", dead_port) as link:
        with _connect(link) as s:
            assert _closed(s)
        assert link.counts.refused == 1


def test_an_mqtt_client_through_the_link_is_cut_and_comes_back(mosquitto):
    with LinkCut(mosquitto.host, mosquitto.port) as link:
        events: list[str] = []
        c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="gw-cut")
        c.on_connect = lambda *_: events.append("up")
        c.on_disconnect = lambda *_: events.append("down")
        c.reconnect_delay_set(0.1, 0.2)
        c.connect(link.host, link.port)
        c.loop_start()
        wait_until(lambda: events == ["up"], 5, "connected through the link")
        link.cut(1.0)
        wait_until(lambda: "down" in events, 5, "the client to see the cut")
        wait_until(lambda: events[-1] == "up" and not link.is_cut, 10, "reconnected after the cut")
        info = c.publish("orchard/v1/s01/status", b"{}", qos=1)
        info.wait_for_publish(5)
        assert info.is_published()
        c.disconnect()
        c.loop_stop()


def test_close_frees_the_port(echo):
    link = LinkCut("127.0.0.1", echo)
    link.start()
    port = link.port
    link.close()
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=1)


def test_close_with_connections_open_ends_their_tasks_quietly(echo, caplog):
    """A proxy closed while clients are still connected (the benchmark's end) ends their forwarding
    tasks and leaves no 'unhandled exception' from the event loop."""
    link = LinkCut("127.0.0.1", echo)
    link.start()
    clients = [_connect(link) for _ in range(3)]
    for s in clients:
        s.sendall(b"x")
        assert s.recv(1) == b"x"
    with caplog.at_level("ERROR", logger="asyncio"):
        link.close()
        time.sleep(0.2)
    assert [r.getMessage() for r in caplog.records if r.name == "asyncio"] == []
    assert link._tasks == set()
    for s in clients:
        assert _closed(s)
        s.close()
