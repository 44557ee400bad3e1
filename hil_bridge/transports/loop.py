"""``loop://NAME``: an in-process loopback (like pyserial's ``loop://``), for tests and self-checks.

What is sent comes back on ``recv`` (``?echo=0`` turns that off); :meth:`LoopTransport.inject`
puts items on the receive side as if a peer had sent them, and :attr:`LoopTransport.sent` keeps
everything sent, so a test can drive a link without any OS resources.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any, ClassVar

from hil_bridge.transports.base import Option, ParsedUrl, Transport, parse_bool

__all__ = ["LoopTransport"]


class LoopTransport(Transport[Any]):
    """Items sent are echoed back (or not), items injected are received; nothing is ever dropped."""

    scheme = "loop"
    OPTIONS: ClassVar[dict[str, Option]] = {
        "echo": Option(parse_bool, True, "receive what is sent"),
    }

    def __init__(self, name: str = "", *, echo: bool = True, url: str | None = None) -> None:
        super().__init__(url or f"loop://{name}")
        self.echo = echo
        self.sent: list[Any] = []
        self._rx: deque[Any] = deque()

    @classmethod
    def from_url(cls, parsed: ParsedUrl, run_dir: Path) -> LoopTransport:
        return cls(parsed.location, echo=parsed.get_flag("echo"), url=parsed.url)

    def inject(self, item: Any) -> None:
        """Queue ``item`` to be received, as if the peer had sent it."""
        self._rx.append(item)

    def _size(self, item: Any) -> int:
        data = getattr(item, "data", item)
        return len(data)

    def _open(self) -> None:
        pass

    def _send(self, item: Any) -> str | None:
        self.sent.append(item)
        if self.echo:
            self._rx.append(item)
        return None

    def _recv(self) -> Any:
        return self._rx.popleft() if self._rx else None

    def _close(self) -> None:
        self._rx.clear()
