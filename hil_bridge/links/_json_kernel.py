"""Compiled per-frame path of the ArduPilot JSON link (numba): replies formatted and served without Python.

ArduSub sends 1200 servo packets per simulated second and the model steps once per control cycle
(0.2 s: 240 frames), so everything between two cycles is interpolation and I/O. Two kernels do it:

* :func:`format_frames` writes a cycle's replies, one JSON line per frame, into one byte buffer
  (``offs[i]:offs[i + 1]`` is frame i). The timestamp comes as text (Python's ``repr``, the shortest
  decimal that reads back as the same double: SITL differences consecutive timestamps, and a frame's
  time is exact from an integer counter). The other numbers are printed with 15 significant digits
  (trailing zeros dropped), positional between 1e-5 and 1e15, else ``d.ddde-N``: the decimal is within
  5e-15 of the value relative to it (one rounding of the scaled mantissa, below the 15th digit), far
  under what SITL keeps (float for the vectors, double for ``timestamp`` and ``position``, parsed by
  ``atof``/``sscanf``). Not finite: 0.0; below 1e-30 or above 1e300 in magnitude: 0.0 too (no state of
  a glider is that small but zero, and 1.8e308 would round up to inf). Python's ``repr`` of the 15
  numbers took 14 us per frame; this takes 2.5 (measured over 240-frame cycles).
* :func:`serve_frames` answers SITL's servo packets for frames ``i0 .. i1 - 1`` of the table, one
  ``recvfrom`` (blocking, with a timeout) + ``sendto`` (libc, called from the compiled loop, the GIL
  released) per frame, as long as each packet is the expected next frame and otherwise byte-identical
  to the last packet the link handled in Python (same size, magic, frame rate and PWM: the same setpoints): then the
  link's state moves exactly as if Python had handled it, and the link applies the counts afterwards.
  Anything else (another size, magic, rate or PWM, a re-sent or skipped frame, an error from the socket,
  no packet within the timeout) ends the call with the packet, if one was read, left in ``pkt`` for the
  Python path, which handles it as every packet used to be.

The libc functions are bound as external symbols (``numba.types.ExternalFunction``), resolved in the
running process (CPython links libc), so the kernels cache like the others.
"""

# ruff: noqa: PLR0917  (numba kernels take flat arrays positionally)
from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit, types

__all__ = ["DONE", "ERROR", "PACKET", "TIMEOUT", "format_frames", "format_number", "serve_frames", "sitl_client",
           "warm"]

DONE, TIMEOUT, PACKET, ERROR = 0, 1, 2, 3
""":func:`serve_frames` outcomes: every frame answered; no packet within the timeout; an unusual packet
in ``pkt`` (its length returned); the socket reported an error (nothing read)."""

_MSG_DONTWAIT = 0x40  # Linux (the pty transport is Linux-only too)
_EAGAIN, _EINTR = 11, 4  # Linux errno values (EWOULDBLOCK is EAGAIN)

_errno: Any = types.ExternalFunction("__errno_location", types.CPointer(types.int32)())
_recvfrom: Any = types.ExternalFunction(
    "recvfrom", types.int64(types.int32, types.voidptr, types.uint64, types.int32, types.voidptr, types.voidptr))
_sendto: Any = types.ExternalFunction(
    "sendto", types.int64(types.int32, types.voidptr, types.uint64, types.int32, types.voidptr, types.uint32))

_DIGITS = 15
_P10 = np.array([10.0 ** k for k in range(23)])  # exact in binary64 up to 1e22
_LO = 10 ** (_DIGITS - 1)
_HI = 10**_DIGITS


def _lit(text: str) -> npt.NDArray[np.uint8]:
    return np.frombuffer(text.encode("ascii"), dtype=np.uint8).copy()


# the reply's literal pieces, in order, around its 16 numbers (ardupilot_json._STATE's layout)
_HEAD = _lit('\n{"timestamp":')
_GYRO = _lit(',"imu":{"gyro":[')
_ACCEL = _lit('],"accel_body":[')
_POS = _lit(']},"position":[')
_VEL = _lit('],"velocity":[')
_ATT = _lit('],"attitude":[')
_RNG = _lit('],"rng_1":')
_END_RNG = _lit('}\n')
_END = _lit(']}\n')
_COMMA = ord(",")


@njit(cache=True)
def _put(out: npt.NDArray[np.uint8], pos: int, lit: npt.NDArray[np.uint8]) -> int:  # pragma: no cover (compiled)
    for k in range(lit.shape[0]):
        out[pos + k] = lit[k]
    return pos + lit.shape[0]


@njit(cache=True)
def _scaled(a: float, k: int) -> float:  # pragma: no cover (compiled)
    """a * 10**k with exact powers (one rounding while |k| <= 22)."""
    if k >= 0:
        while k > 22:
            a *= 1e22
            k -= 22
        return a * _P10[k]
    k = -k
    while k > 22:
        a /= 1e22
        k -= 22
    return a / _P10[k]


@njit(cache=True)
def _put_number(out: npt.NDArray[np.uint8], pos: int, x: float) -> int:  # pragma: no cover (compiled)
    """``x`` as decimal text (see the module docstring) at ``out[pos:]``; returns the end."""
    if x - x != 0.0 or abs(x) < 1e-30 or abs(x) > 1e300:  # NaN, +-inf, zero, tiny and absurd
        out[pos] = 48  # "0.0"
        out[pos + 1] = 46
        out[pos + 2] = 48
        return pos + 3
    if x < 0.0:
        out[pos] = 45  # "-"
        pos += 1
        x = -x
    e = math.floor(math.log10(x))
    s = _scaled(x, _DIGITS - 1 - e)
    if s >= _HI - 0.5:  # log10 rounded up across a power of ten
        e += 1
        s = _scaled(x, _DIGITS - 1 - e)
    elif s < _LO:
        e -= 1
        s = _scaled(x, _DIGITS - 1 - e)
    m = int(s + 0.5)
    if m >= _HI:  # 9.99...95 rounds up to the next power of ten
        m //= 10
        e += 1
    nd = _DIGITS
    while m % 10 == 0:  # m >= 10**14 > 0: ends
        m //= 10
        nd -= 1
    if -5 <= e < _DIGITS:
        if e < 0:  # 0.000ddd
            out[pos] = 48
            out[pos + 1] = 46
            pos += 2
            for _ in range(-e - 1):
                out[pos] = 48
                pos += 1
            return _digits(out, pos, m, nd, nd)
        if nd > e + 1:  # ddd.ddd
            return _digits(out, pos, m, nd, e + 1)
        pos = _digits(out, pos, m, nd, nd)  # ddd000.0
        for _ in range(e + 1 - nd):
            out[pos] = 48
            pos += 1
        out[pos] = 46
        out[pos + 1] = 48
        return pos + 2
    if nd > 1:  # d.ddde-N
        pos = _digits(out, pos, m, nd, 1)
    else:
        out[pos] = 48 + m
        out[pos + 1] = 46
        out[pos + 2] = 48
        pos += 3
    out[pos] = 101  # "e"
    pos += 1
    if e < 0:
        out[pos] = 45
        pos += 1
        e = -e
    if e >= 100:
        out[pos] = 48 + e // 100
        pos += 1
    if e >= 10:
        out[pos] = 48 + (e // 10) % 10
        pos += 1
    out[pos] = 48 + e % 10
    return pos + 1


@njit(cache=True)
def _digits(out: npt.NDArray[np.uint8], pos: int, m: int, nd: int, point: int) -> int:  # pragma: no cover
    """The ``nd`` digits of ``m`` at ``out[pos:]``, a decimal point after the first ``point`` of them
    when ``point < nd``; returns the end."""
    end = pos + nd + (1 if point < nd else 0)
    k = end - 1
    for idx in range(nd - 1, -1, -1):
        out[k] = 48 + m % 10
        m //= 10
        k -= 1
        if idx == point:
            out[k] = 46
            k -= 1
    return end


@njit(cache=True)
def _put_vector(out: npt.NDArray[np.uint8], pos: int, row: npt.NDArray[np.float64], c0: int,
                dn: float, de: float) -> int:  # pragma: no cover (compiled)
    pos = _put_number(out, pos, row[c0] - dn)
    out[pos] = _COMMA
    pos = _put_number(out, pos + 1, row[c0 + 1] - de)
    out[pos] = _COMMA
    return _put_number(out, pos + 1, row[c0 + 2])


_MAX_FRAME = 1024
"""Bytes a reply can take at most, its timestamp aside: 16 numbers of at most 22 characters and 130 literal ones."""


@njit(cache=True)
def format_frames(ts: npt.NDArray[np.uint8], rows: npt.NDArray[np.float64], home_n: float, home_e: float,
                  rng: float, has_rng: bool) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:  # pragma: no cover
    """Replies for frames with timestamps ``ts`` (their texts, in s, separated by commas) and states
    ``rows`` (the 15 reply columns: gyro, accel_body, position NED, velocity NED, attitude; position
    taken from ``home``), ``rng_1`` when ``has_rng``: (bytes, offsets), frame i at ``out[offs[i]:offs[i + 1]]``."""
    n = rows.shape[0]
    out = np.empty(n * _MAX_FRAME + ts.shape[0], np.uint8)
    offs = np.empty(n + 1, np.int64)
    pos = 0
    t = 0
    for i in range(n):
        offs[i] = pos
        row = rows[i]
        pos = _put(out, pos, _HEAD)
        while t < ts.shape[0] and ts[t] != _COMMA:
            out[pos] = ts[t]
            pos += 1
            t += 1
        t += 1
        pos = _put(out, pos, _GYRO)
        pos = _put_vector(out, pos, row, 0, 0.0, 0.0)
        pos = _put(out, pos, _ACCEL)
        pos = _put_vector(out, pos, row, 3, 0.0, 0.0)
        pos = _put(out, pos, _POS)
        pos = _put_vector(out, pos, row, 6, home_n, home_e)
        pos = _put(out, pos, _VEL)
        pos = _put_vector(out, pos, row, 9, 0.0, 0.0)
        pos = _put(out, pos, _ATT)
        pos = _put_vector(out, pos, row, 12, 0.0, 0.0)
        if has_rng:
            pos = _put(out, pos, _RNG)
            pos = _put_number(out, pos, rng)
            pos = _put(out, pos, _END_RNG)
        else:
            pos = _put(out, pos, _END)
    offs[n] = pos
    return out, offs


def warm() -> None:
    """Load (or, once after an install, compile: about 8 s) the two link kernels before SITL's first packet."""
    format_frames(np.frombuffer(b"0.0", np.uint8), np.zeros((1, 15)), 0.0, 0.0, 0.0, False)
    z = np.zeros(64, np.uint8)
    serve_frames(-1, False, 0, 0, z, np.zeros(1, np.int64), z[:40], 0, z, z, np.zeros(1, np.uint32),
                 np.zeros(5, np.int64))  # no frames: returns at once, no call into the C library


def format_number(x: float) -> str:
    """One number as the replies print it (for the tests and the scalar encoder)."""
    buf = np.empty(32, np.uint8)
    return bytes(buf[: _format_one(buf, float(x))]).decode("ascii")


@njit(cache=True)
def _format_one(buf: npt.NDArray[np.uint8], x: float) -> int:  # pragma: no cover (compiled)
    return _put_number(buf, 0, x)


@njit(nogil=True, cache=True)
def serve_frames(fd: int, wait: bool, i0: int, i1: int, out: npt.NDArray[np.uint8], offs: npt.NDArray[np.int64],
                 last: npt.NDArray[np.uint8], expect: int, pkt: npt.NDArray[np.uint8], addr: npt.NDArray[np.uint8],
                 alen: npt.NDArray[np.uint32], res: npt.NDArray[np.int64]) -> int:  # pragma: no cover (compiled)
    """Answer frames ``i0 .. i1 - 1`` (see the module docstring); returns the outcome.

    ``wait``: the caller has made ``fd`` blocking with a receive timeout (``SO_RCVTIMEO``), so one
    ``recvfrom`` waits for each packet (no ``poll`` before it); else only packets already queued are
    read. ``last``: the last packet handled in Python (its frame count bytes 4:8 are not compared);
    ``expect``: the frame count of the first packet. ``res`` receives [frames answered, the last
    answered frame's count, reply bytes sent, replies the socket refused, length of the packet left in
    ``pkt``]; ``addr``/``alen`` the last sender (each reply goes to its packet's sender). A signal
    (EINTR) ends the call as a timeout does, so that Python sees it."""
    n = last.shape[0]
    flags = 0 if wait else _MSG_DONTWAIT
    answered = 0
    sent_bytes = 0
    refused = 0
    got = 0
    outcome = DONE
    i = i0
    while i < i1:
        alen[0] = addr.shape[0]
        got = _recvfrom(fd, pkt.ctypes, pkt.shape[0], flags, addr.ctypes, alen.ctypes)
        if got < 0:
            err = _errno()[0]
            got = 0
            outcome = TIMEOUT if err in (_EAGAIN, _EINTR) else ERROR
            break
        same = got == n
        if same:
            for k in range(n):
                if (k < 4 or k >= 8) and pkt[k] != last[k]:
                    same = False
                    break
        count = np.int64(pkt[4]) | (np.int64(pkt[5]) << 8) | (np.int64(pkt[6]) << 16) | (np.int64(pkt[7]) << 24) \
            if got >= 8 else -1
        if not same or count != expect:
            outcome = PACKET
            break
        a = offs[i]
        size = offs[i + 1] - a
        if _sendto(fd, out[a:].ctypes, size, _MSG_DONTWAIT, addr.ctypes, alen[0]) == size:
            sent_bytes += size
        else:
            refused += 1
        answered += 1
        expect += 1
        got = 0
        i += 1
    res[0] = answered
    res[1] = expect - 1
    res[2] = sent_bytes
    res[3] = refused
    res[4] = got
    return outcome


@njit(nogil=True, cache=True)
def sitl_client(fd: int, first: int, frames: int, rate_hz: int, pkt: npt.NDArray[np.uint8],  # pragma: no cover
                dest: npt.NDArray[np.uint8], dest_len: int, buf: npt.NDArray[np.uint8],
                res: npt.NDArray[np.int64]) -> int:
    """The benchmark's SITL stand-in, as cheap as a client can be: for frame_count first .. frames - 1, send
    ``pkt`` (a servo packet; its count bytes 4:8 and rate 2:4 set here) to ``dest`` and wait for the
    reply (``fd`` blocking with a receive timeout); a timeout re-sends the same frame, as SITL does.
    A reply must be a JSON line (``\\n{`` ... ``}\\n``). ``res`` receives [frames answered, timeouts,
    replies that were not JSON lines, reply bytes]. Returns 0, or -1 after 10 timeouts in a row."""
    pkt[2] = rate_hz & 0xFF
    pkt[3] = (rate_hz >> 8) & 0xFF
    answered = 0
    timeouts = 0
    bad = 0
    nbytes = 0
    row = 0
    c = first
    src = np.zeros(128, np.uint8)
    slen = np.zeros(1, np.uint32)
    while c < frames:
        pkt[4] = c & 0xFF
        pkt[5] = (c >> 8) & 0xFF
        pkt[6] = (c >> 16) & 0xFF
        pkt[7] = (c >> 24) & 0xFF
        _sendto(fd, pkt.ctypes, pkt.shape[0], 0, dest.ctypes, dest_len)
        slen[0] = 128
        got = _recvfrom(fd, buf.ctypes, buf.shape[0], 0, src.ctypes, slen.ctypes)
        if got < 0:
            timeouts += 1
            row += 1
            if row >= 10:
                break
            continue
        row = 0
        if got < 4 or buf[0] != 10 or buf[1] != 123 or buf[got - 2] != 125 or buf[got - 1] != 10:
            bad += 1
        nbytes += got
        answered += 1
        c += 1
    res[0] = answered
    res[1] = timeouts
    res[2] = bad
    res[3] = nbytes
    return 0 if c >= frames else -1
