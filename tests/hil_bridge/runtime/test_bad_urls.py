"""Bad transport URLs a new user writes: each a one-line error that names the URL and the problem, at open
(issue 14). The rig and instrument are named by the run loop that opens the port."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_bridge.errors import ConfigError, HilBridgeError, TransportError
from hil_bridge.transports import TRANSPORTS, open_transport


@pytest.mark.parametrize(("url", "words"), [
    ("pty://", "no port name"),
    ("pty:///tmp/x/ttyGPS", "is a path"),
    ("pty://a/b", "is a path"),
    ("pty://..", "not a port name"),
    ("pty://tty GPS", "' '"),
    ("pty://ttyGPS?min_baud=fast", "baud rate"),
    ("pty://ttyGPS?max_backlog=-1", ">= 1"),
    ("pty://ttyGPS?baud=9600", "unknown option 'baud'"),
])
def test_bad_pty_urls_say_what_is_wrong(url: str, words: str, tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as ei:
        open_transport(url, run_dir=tmp_path).open()
    msg = str(ei.value)
    assert "\n" not in msg and url.split("?", maxsplit=1)[0] in msg and words in msg
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("url", ["udp://nohost.invalid:9999", "tcp://nohost.invalid:9999"])
def test_unresolvable_hosts_fail_at_open(url: str, tmp_path: Path) -> None:
    """`.invalid` never resolves (RFC 6761): refused at open instead of dropping every message later."""
    t = TRANSPORTS.create(url, tmp_path)
    with pytest.raises(TransportError) as ei:
        t.open()
    assert isinstance(ei.value, HilBridgeError)
    msg = str(ei.value)
    assert "\n" not in msg and url in msg and "cannot resolve host 'nohost.invalid'" in msg
    assert not t.is_open


def test_a_host_name_is_resolved_once_and_used(tmp_path: Path) -> None:
    server = open_transport("udp://127.0.0.1:0?listen", run_dir=tmp_path).open()
    try:
        port = server.local_address()[1]  # type: ignore[attr-defined]
        client = open_transport(f"udp://localhost:{port}", run_dir=tmp_path).open()
        try:
            assert client.send(b"hello")
            import select

            select.select([server.fileno()], [], [], 5.0)
            assert server.recv() == b"hello"
        finally:
            client.close()
    finally:
        server.close()


@pytest.mark.parametrize(("url", "words"), [
    ("udp://nohost.invalid:9999", "cannot resolve host 'nohost.invalid'"),
    ("pty://a/b", "is a path"),
    ("pty://ttyGPS?max_bakclog=5", "did you mean|unknown option 'max_bakclog'"),
])
def test_a_rig_with_a_bad_port_names_the_file_the_instrument_and_the_url(url: str, words: str,
                                                                          tmp_path: Path) -> None:
    """Through `hil-bridge run RIG.toml`: the loop opens the port, and its one line says where it is written."""
    import contextlib
    import io
    import re

    from hil_bridge.cli import main
    from hil_bridge.paths import PROFILES_DIR

    text = (PROFILES_DIR / "rigs" / "loopback.toml").read_text()
    rig = tmp_path / "my-rig.toml"
    rig.write_text(text.replace('"pty://ttyGPS?max_backlog=16384"', f'"{url}"'))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["run", str(rig), "--duration", "1m", "--run-dir", str(tmp_path / "run"),
                   "--summary", str(tmp_path / "s.json")])
    assert rc != 0
    lines = [x for x in err.getvalue().splitlines() if x.startswith("hil-bridge run:")]
    assert len(lines) == 1, err.getvalue()
    assert "my-rig.toml" in lines[0] and "instrument 'gps'" in lines[0] and url.split("?", maxsplit=1)[0] in lines[0]
    assert re.search(words, lines[0]), lines[0]
