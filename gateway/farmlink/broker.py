"""Where the farm's MQTT broker is and how to log in to it, for both ends of the farm link (the
gateway's publisher and the farm's ingest): mqtt://[NAME@]HOST[:PORT] or, over TLS,
mqtts://[NAME@]HOST[:PORT]. The password never goes in the URL (it would show in `ps` and in shell
histories): it comes from an environment variable the caller names."""
from __future__ import annotations

import os
import ssl
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlsplit

import paho.mqtt.client as mqtt

PORTS = {"mqtt": 1883, "mqtts": 8883}


@dataclass(frozen=True)
class Broker:
    host: str
    port: int
    tls: bool = False
    username: str | None = None

    @property
    def url(self) -> str:
        user = f"{self.username}@" if self.username else ""
        return f"{'mqtts' if self.tls else 'mqtt'}://{user}{self.host}:{self.port}"


def parse_broker(url: str, what: str = "broker") -> Broker:
    """A Broker from its URL; ValueError naming `what` (the option) and what is wrong."""
    u = urlsplit(url)
    if u.scheme not in PORTS or not u.hostname:
        raise ValueError(f"{what} {url!r}: give the broker as mqtt://[NAME@]HOST[:PORT] or mqtts://...")
    try:
        port = u.port or PORTS[u.scheme]
    except ValueError:
        raise ValueError(f"{what} {url!r}: the port is not a number 1..65535") from None
    if u.password is not None:
        raise ValueError(f"{what} {url!r}: no password in the URL; it is read from the environment")
    if u.path not in ("", "/") or u.query or u.fragment:
        raise ValueError(f"{what} {url!r}: no path or query: mqtt://[NAME@]HOST[:PORT]")
    return Broker(u.hostname, port, u.scheme == "mqtts", unquote(u.username) if u.username else None)


def password(broker: Broker, password_env: str, ca_file: Path | str | None = None) -> str | None:
    """The password to log in with (None: anonymous), checked before any connection is tried:
    ValueError when the URL names a user and $password_env is unset, or a CA file is given for a
    plain mqtt:// broker or is not there."""
    if ca_file is not None and not broker.tls:
        raise ValueError(f"broker {broker.url}: a CA file is for mqtts:// only")
    if ca_file is not None and not Path(ca_file).is_file():
        raise ValueError(f"broker {broker.url}: CA file {ca_file}: not found")
    if broker.username is None:
        return None
    secret = os.environ.get(password_env)
    if secret is None:
        raise ValueError(f"broker {broker.url}: user {broker.username!r} needs its password in ${password_env}")
    return secret


def log_in(client: mqtt.Client, broker: Broker, password_env: str, ca_file: Path | str | None = None) -> None:
    """Sets the client's credentials and TLS for `broker` (TLS verified against ca_file, or the
    system's CAs); the errors of password()."""
    secret = password(broker, password_env, ca_file)
    if broker.username is not None:
        client.username_pw_set(broker.username, secret)
    if broker.tls:
        client.tls_set_context(ssl.create_default_context(cafile=str(ca_file) if ca_file is not None else None))
