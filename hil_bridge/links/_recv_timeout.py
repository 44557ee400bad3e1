"""A socket made blocking with a receive timeout while a compiled loop reads it, for the links'
compiled paths (``_json_kernel``, ``_px4_kernel``)."""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
import struct
from collections.abc import Iterator

__all__ = ["RecvTimeout"]


class RecvTimeout:
    """``waiting(ms)``: the socket blocking with a receive timeout (``SO_RCVTIMEO``) of ``ms`` while the
    compiled loop runs (one ``recv`` per message instead of ``poll`` and ``recv``: ``poll`` first cost
    10 % more CPU, measured), non-blocking again after it, as the transports keep it; 0 leaves it
    non-blocking (the loop reads only what is queued). The timeout is set again only when it changes."""

    __slots__ = ("fd", "sock", "timeout_ms")

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.fd = sock.fileno()
        self.timeout_ms = -1

    @contextlib.contextmanager
    def waiting(self, timeout_ms: int) -> Iterator[None]:
        if timeout_ms <= 0:
            yield
            return
        if timeout_ms != self.timeout_ms:
            tv = struct.pack("@ll", timeout_ms // 1000, timeout_ms % 1000 * 1000)  # struct timeval
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, tv)
            self.timeout_ms = timeout_ms
        flags = fcntl.fcntl(self.fd, fcntl.F_GETFL)
        fcntl.fcntl(self.fd, fcntl.F_SETFL, flags & ~os.O_NONBLOCK)
        try:
            yield
        finally:
            fcntl.fcntl(self.fd, fcntl.F_SETFL, flags)
