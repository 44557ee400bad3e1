"""``udp://host:port`` and ``tcp://host:port`` (clients, or servers with ``?listen``).

Servers bind to loopback (127.0.0.1) unless the URL names another address: ``udp://:14550?listen``
listens on 127.0.0.1:14550, ``udp://0.0.0.0:14550?listen`` on every interface (say so on purpose).

* UDP client: sends datagrams to host:port from an ephemeral local port; receives what is sent back.
* UDP server: receives from anyone; replies go to the last sender (the ArduPilot JSON physics
  convention), or to ``?peer=host:port``. Until someone has sent, output is dropped and counted.
* TCP client: connects without blocking and retries every ``retry_s`` seconds until the server
  is up; output is dropped while not connected. A stream: ``recv`` returns chunks of bytes.
* TCP server: accepts any number of clients; output goes to every client (like an instrument's
  network port); a client that lets more than ``max_backlog`` bytes pile up loses messages.
"""

from __future__ import annotations

import contextlib
import errno
import ipaddress
import select
import socket
import time
from pathlib import Path
from typing import ClassVar

from hil_bridge.errors import ConfigError, TransportError
from hil_bridge.transports.base import Option, ParsedUrl, Transport, parse_bool

__all__ = ["TcpTransport", "UdpTransport", "resolve", "split_host_port"]

LOOPBACK = "127.0.0.1"
ACCEPT_EVERY_NS = 20_000_000
"""How often a TCP server's send() looks for new clients (pump() looks every time)."""


def split_host_port(url: str, location: str, *, default_host: str = LOOPBACK) -> tuple[str, int]:
    """``host:port`` (host may be empty, meaning loopback; IPv6 in brackets) -> ``(host, port)``."""
    host, sep, port_s = location.rpartition(":")
    if not sep:
        raise ConfigError(f"{url!r}: expected host:port, got {location!r}")
    host = host.strip("[]") or default_host
    try:
        port = int(port_s)
    except ValueError:
        raise ConfigError(f"{url!r}: port must be a number, got {port_s!r}") from None
    if not 0 <= port <= 65535:
        raise ConfigError(f"{url!r}: port must be in 0..65535, got {port}")
    return host, port


def resolve(url: str, host: str, port: int, kind: socket.SocketKind) -> tuple[str, int]:
    """``host`` resolved to a numeric address, once, when the transport opens: a name that does not
    resolve is a one-line :class:`TransportError` naming the URL (not a stream of silent drops)."""
    try:
        infos = socket.getaddrinfo(host, port, type=kind)
    except socket.gaierror as exc:
        raise TransportError(f"{url}: cannot resolve host {host!r}: {exc.strerror}") from None
    except UnicodeError:  # an IDNA label that is too long or empty
        raise TransportError(f"{url}: {host!r} is not a valid host name") from None
    # prefer IPv4 (the loopback services of a bench are there), else the first answer
    *_, addr = next((i for i in infos if i[0] == socket.AF_INET), infos[0])
    return str(addr[0]), int(addr[1])


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def _peer(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host.strip("[]") or LOOPBACK, int(port)


class UdpTransport(Transport[bytes]):
    """Datagrams over UDP; one ``send`` is one datagram."""

    scheme = "udp"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "listen": Option(parse_bool, False, "bind host:port and answer whoever sends"),
        "peer": Option(_peer, None, "server: send to this host:port instead of the last sender"),
    }

    def __init__(self, host: str, port: int, *, listen: bool = False, peer: tuple[str, int] | None = None,
                 url: str | None = None) -> None:
        super().__init__(url or f"udp://{host}:{port}{'?listen' if listen else ''}")
        self.host, self.port, self.listen = host, port, listen
        self.peer: tuple[str, int] | None = peer if listen else (host, port)
        self._reply_to_sender = listen and peer is None
        self._sock: socket.socket | None = None

    @classmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> UdpTransport:
        host, port = split_host_port(parsed.url, parsed.location)
        peer = parsed.options["peer"]
        return cls(host, port, listen=parsed.get_flag("listen"),
                   peer=peer if isinstance(peer, tuple) else None, url=parsed.url)

    @property
    def address(self) -> str:
        if self._sock is not None and self.listen:
            h, p = self._sock.getsockname()[:2]
            return f"{h}:{p}"
        return f"{self.host}:{self.port}"

    def local_address(self) -> tuple[str, int]:
        """The bound (host, port); for a server with port 0, the port the OS chose."""
        if self._sock is None:
            raise TransportError(f"{self.url}: not open")
        h, p = self._sock.getsockname()[:2]
        return str(h), int(p)

    def fileno(self) -> int | None:
        return self._sock.fileno() if self._sock is not None else None

    @property
    def sock(self) -> socket.socket | None:
        """The open socket (for a compiled reader that calls the C library on its descriptor), else None."""
        return self._sock

    @property
    def replies_to_sender(self) -> bool:
        """A server that answers whoever sent last (no fixed ``peer``)."""
        return self._reply_to_sender

    def _open(self) -> None:
        if self.listen:
            local = self.host
            if self.peer is not None:
                self.peer = resolve(self.url, *self.peer, socket.SOCK_DGRAM)
        else:
            self.peer = resolve(self.url, self.host, self.port, socket.SOCK_DGRAM)
            local = self.peer[0]
        s = socket.socket(_family(local), socket.SOCK_DGRAM)
        try:
            if self.listen:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                s.bind((self.host, self.port))
            elif _is_loopback(local):
                # a client of a local service listens for its answers on loopback only
                s.bind(("::1" if ":" in local else LOOPBACK, 0))
            s.setblocking(False)
        except OSError:
            s.close()
            raise
        self._sock = s

    def _send(self, item: bytes) -> str | None:
        assert self._sock is not None
        if self.peer is None:
            return "no peer yet"
        try:
            self._sock.sendto(item, self.peer)
        except BlockingIOError:
            return "send buffer full"
        except OSError as exc:  # ECONNREFUSED from an earlier ICMP, EMSGSIZE, unreachable network
            return f"send failed: {errno.errorcode.get(exc.errno or 0, exc.errno)}"
        return None

    def _recv(self) -> bytes | None:
        assert self._sock is not None
        while True:
            try:
                data, sender = self._sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return None
            except ConnectionRefusedError:
                continue  # an ICMP error for an earlier datagram; nothing to read
            if self._reply_to_sender:
                self.peer = (sender[0], sender[1])
            return data

    def _close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class _Conn:
    """One TCP connection with its unsent output."""

    __slots__ = ("out", "sock")

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.out = bytearray()


class TcpTransport(Transport[bytes]):
    """A byte stream over TCP, as client or as server (``?listen``)."""

    scheme = "tcp"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "listen": Option(parse_bool, False, "accept clients on host:port instead of connecting"),
        "max_backlog": Option(int, 65536, "unsent bytes a connection may hold before messages are dropped"),
        "retry_s": Option(float, 1.0, "client: seconds between connection attempts"),
    }

    def __init__(self, host: str, port: int, *, listen: bool = False, max_backlog: int = 65536,
                 retry_s: float = 1.0, url: str | None = None) -> None:
        super().__init__(url or f"tcp://{host}:{port}{'?listen' if listen else ''}")
        self.host, self.port, self.listen = host, port, listen
        self.max_backlog, self.retry_s = max_backlog, retry_s
        self._server: socket.socket | None = None
        self._conns: list[_Conn] = []
        self._connecting: socket.socket | None = None
        self._target: tuple[str, int] = (host, port)
        self._next_try_ns = 0
        self._next_accept_ns = 0
        self._rr = 0
        self.connects = 0
        self.disconnects = 0

    @classmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> TcpTransport:
        host, port = split_host_port(parsed.url, parsed.location)
        return cls(host, port, listen=parsed.get_flag("listen"), max_backlog=parsed.get_int("max_backlog"),
                   retry_s=parsed.get_float("retry_s"), url=parsed.url)

    @property
    def address(self) -> str:
        if self._server is not None:
            h, p = self._server.getsockname()[:2]
            return f"{h}:{p}"
        return f"{self.host}:{self.port}"

    @property
    def connected(self) -> int:
        """Number of live connections (0 or 1 for a client)."""
        return len(self._conns)

    @property
    def stream_sock(self) -> socket.socket | None:
        """The one connection's socket while nothing is queued for it (for a compiled loop that calls
        the C library on its descriptor), else None."""
        if len(self._conns) == 1 and not self._conns[0].out:
            return self._conns[0].sock
        return None

    def local_address(self) -> tuple[str, int]:
        """A server's bound (host, port); with port 0, the port the OS chose."""
        if self._server is None:
            raise TransportError(f"{self.url}: not a listening server, or not open")
        h, p = self._server.getsockname()[:2]
        return str(h), int(p)

    def fileno(self) -> int | None:
        if self._conns:
            return self._conns[0].sock.fileno()
        return self._server.fileno() if self._server is not None else None

    def status(self) -> dict[str, object]:
        return {**super().status(), "connected": len(self._conns), "connects": self.connects,
                "disconnects": self.disconnects}

    def _open(self) -> None:
        if self.listen:
            s = socket.socket(_family(self.host), socket.SOCK_STREAM)
            try:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                s.bind((self.host, self.port))
                s.listen(8)
                s.setblocking(False)
            except OSError:
                s.close()
                raise
            self._server = s
        else:
            self._target = resolve(self.url, self.host, self.port, socket.SOCK_STREAM)
            self._try_connect()

    def _try_connect(self) -> None:
        s = socket.socket(_family(self._target[0]), socket.SOCK_STREAM)
        s.setblocking(False)
        rc = s.connect_ex(self._target)
        if rc in (0, errno.EINPROGRESS):
            self._connecting = s
            self._check_connecting()
        else:
            s.close()
        self._next_try_ns = time.monotonic_ns() + int(self.retry_s * 1e9)

    def _check_connecting(self) -> None:
        s = self._connecting
        if s is None:
            return
        _, w, _ = select.select([], [s], [], 0)
        if not w:
            return
        self._connecting = None
        if s.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR) == 0:
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._conns.append(_Conn(s))
            self.connects += 1
        else:
            s.close()

    def _accept(self) -> None:
        assert self._server is not None
        while True:
            try:
                s, _ = self._server.accept()
            except (BlockingIOError, InterruptedError):
                break
            s.setblocking(False)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._conns.append(_Conn(s))
            self.connects += 1
        self._next_accept_ns = time.monotonic_ns() + ACCEPT_EVERY_NS

    def _pump(self) -> None:
        if self._server is not None:
            self._accept()
        elif not self._conns:
            if self._connecting is not None:
                self._check_connecting()
            elif time.monotonic_ns() >= self._next_try_ns:
                self._try_connect()
        for c in list(self._conns):
            self._flush(c)

    def _flush(self, c: _Conn) -> None:
        if not c.out:
            return
        try:
            n = c.sock.send(c.out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop_conn(c)
            return
        del c.out[:n]

    def _drop_conn(self, c: _Conn) -> None:
        if c in self._conns:
            self._conns.remove(c)
            self.disconnects += 1
        with contextlib.suppress(OSError):
            c.sock.close()

    def _send(self, item: bytes) -> str | None:
        # a server looks for new clients at most every ACCEPT_EVERY_NS from here (pump() always does):
        # an accept() per send was one more system call per message of a lockstep link
        if self._server is not None:
            if not self._conns or time.monotonic_ns() >= self._next_accept_ns:
                self._accept()
        elif not self._conns:
            self._pump()
        if not self._conns:
            return "not connected"
        taken = 0
        for c in tuple(self._conns):  # (a failed send drops its connection from the list)
            if c.out:
                if len(c.out) + len(item) > self.max_backlog:
                    continue
                c.out += item
                self._flush(c)
            else:  # nothing queued: straight to the socket, the rest (if any) queued
                try:
                    n = c.sock.send(item)
                except (BlockingIOError, InterruptedError):
                    n = 0
                except OSError:
                    self._drop_conn(c)
                    continue
                if n < len(item):
                    c.out += item[n:]
            taken += 1
        return None if taken else "peer not reading"

    def _recv(self) -> bytes | None:
        if not self._conns:
            self._pump()
        n = len(self._conns)
        for i in range(n):
            c = self._conns[(self._rr + i) % n]
            try:
                data = c.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self._drop_conn(c)
                return None
            if not data:  # orderly shutdown by the peer
                self._drop_conn(c)
                return None
            self._rr = (self._rr + i + 1) % max(1, n)
            return data
        return None

    def _close(self) -> None:
        for c in list(self._conns):
            self._drop_conn(c)
        if self._connecting is not None:
            self._connecting.close()
            self._connecting = None
        if self._server is not None:
            self._server.close()
            self._server = None
