"""A gateway's farm link that can be cut: a TCP proxy on 127.0.0.1 (its own ephemeral port) that
forwards to the broker, and on cut() drops every connection and refuses new ones for a while.

It stands for the Wi-Fi or LTE that drops in the rows, in the tests and the benchmark: the gateway
connects to the proxy instead of the broker. A real drop is noticed by MQTT's keepalive; here the
client sees its connection closed at once, so what is measured is the replay, not a timeout."""
from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from dataclasses import dataclass
from types import TracebackType
from typing import Self

HOST = "127.0.0.1"
_CHUNK = 65536


@dataclass
class LinkCounts:
    accepted: int = 0   # connections forwarded to the target
    refused: int = 0    # connections closed at once: the link was cut, or the target was down
    cut: int = 0        # connections dropped by a cut
    bytes_up: int = 0   # client -> target
    bytes_down: int = 0  # target -> client


class LinkCut:
    """with LinkCut(broker.host, broker.port) as link: connect to link.port; link.cut(60) drops
    the link for 60 s (returns at once), link.cut() until link.restore()."""

    def __init__(self, target_host: str, target_port: int, port: int = 0) -> None:
        self.target = (target_host, target_port)
        self.host = HOST
        self.port = port
        self.counts = LinkCounts()
        self.returned_at: float | None = None  # time.time() when the last cut ended
        self._down_until: float | None = None  # time.monotonic(); inf = until restore()
        self._loop = asyncio.new_event_loop()
        self._server: asyncio.Server | None = None
        self._conns: set[asyncio.StreamWriter] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self._restore_handle: asyncio.TimerHandle | None = None
        self._thread = threading.Thread(target=self._loop.run_forever, name=f"linkcut->{target_port}", daemon=True)

    @property
    def url(self) -> str:
        return f"mqtt://{self.host}:{self.port}"

    @property
    def is_cut(self) -> bool:
        return self._down_until is not None

    def start(self) -> None:
        self._thread.start()
        self._server = asyncio.run_coroutine_threadsafe(
            asyncio.start_server(self._serve, self.host, self.port, reuse_address=True), self._loop).result(10)
        self.port = int(self._server.sockets[0].getsockname()[1])

    def cut(self, seconds: float | None = None) -> None:
        """Drops every connection now and refuses new ones for `seconds` (None: until restore())."""
        asyncio.run_coroutine_threadsafe(self._cut(seconds), self._loop).result(10)

    def restore(self) -> None:
        asyncio.run_coroutine_threadsafe(self._restore(), self._loop).result(10)

    def close(self) -> None:
        if not self._thread.is_alive():
            return
        asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop).result(10)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10)
        self._loop.close()

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    # --- on the proxy's own event loop ---

    async def _cut(self, seconds: float | None) -> None:
        if self._restore_handle is not None:
            self._restore_handle.cancel()
            self._restore_handle = None
        self._down_until = float("inf") if seconds is None else time.monotonic() + seconds
        for w in list(self._conns):
            self.counts.cut += 1
            w.transport.abort()
        self._conns.clear()
        if seconds is not None:
            self._restore_handle = self._loop.call_later(seconds, self._back)

    async def _restore(self) -> None:
        if self._restore_handle is not None:
            self._restore_handle.cancel()
            self._restore_handle = None
        if self._down_until is not None:
            self._back()

    def _back(self) -> None:
        self._down_until = None
        self._restore_handle = None
        self.returned_at = time.time()

    async def _shutdown(self) -> None:
        if self._server is not None:
            self._server.close()
        for w in list(self._conns):
            w.transport.abort()
        self._conns.clear()
        for t in list(self._tasks):
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        if self._server is not None:
            await self._server.wait_closed()

    async def _serve(self, c_reader: asyncio.StreamReader, c_writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._tasks.add(task)
        try:
            await self._forward(c_reader, c_writer)
        except asyncio.CancelledError:
            # close() cancels it: the task ends quietly (Python 3.11's stream server calls
            # task.exception() on a cancelled handler and logs the CancelledError as unhandled)
            pass
        finally:
            self._tasks.discard(task)

    async def _forward(self, c_reader: asyncio.StreamReader, c_writer: asyncio.StreamWriter) -> None:
        if self._down_until is not None:
            self.counts.refused += 1
            c_writer.transport.abort()
            return
        try:
            t_reader, t_writer = await asyncio.open_connection(*self.target)
        except OSError:
            self.counts.refused += 1
            c_writer.transport.abort()
            return
        if self._down_until is not None:  # cut while we were connecting
            self.counts.refused += 1
            c_writer.transport.abort()
            t_writer.transport.abort()
            return
        self.counts.accepted += 1
        self._conns |= {c_writer, t_writer}
        await asyncio.gather(self._pump(c_reader, t_writer, up=True), self._pump(t_reader, c_writer, up=False))
        self._conns -= {c_writer, t_writer}
        for w in (c_writer, t_writer):
            w.transport.abort()

    async def _pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, up: bool) -> None:
        with contextlib.suppress(OSError, asyncio.IncompleteReadError):
            while data := await reader.read(_CHUNK):
                if writer.transport.is_closing():
                    break
                writer.write(data)
                await writer.drain()
                if up:
                    self.counts.bytes_up += len(data)
                else:
                    self.counts.bytes_down += len(data)
        # one side ended: end the other too (half-open links are not what a dropped link leaves)
        writer.transport.abort()
