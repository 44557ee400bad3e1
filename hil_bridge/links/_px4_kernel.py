"""Compiled per-step path of the PX4 link (numba): a cycle's lockstep steps played without Python.

PX4 SITL answers every 4 ms step with one HIL_ACTUATOR_CONTROLS and waits for the next HIL_SENSOR;
the link already frames a cycle's steps at once (``px4._Steps``: wire bytes and tlog records per
step), so playing a step is one ``send`` of a slice and one ``recv`` of the answer. Through Python
that was ~60 us of the bridge's CPU per step besides the two system calls (py-spy, PX4 SITL on this
machine), as much as PX4 spends on a step itself. :func:`serve_steps` plays steps ``i0 .. i1 - 1``:

* sends step i's bytes (``wire[wend[i - 1]:wend[i]]``, ``MSG_DONTWAIT | MSG_NOSIGNAL``), then reads
  until the answer is whole: exactly one HIL_ACTUATOR_CONTROLS frame (MAVLink 2, unsigned, the
  untruncated 81-byte payload: PX4's ``mode`` always has the custom-mode bit, so nothing is trimmed)
  with a good CRC, nothing else in the read. Its controls go to ``ctl``, its verdict (what
  ``ChannelMap.apply`` and the link make of it) to the counters, and the frame, as a tlog record
  after the step's own records, to ``tlog_out`` (the order the Python path writes);
* stops after an answer without the lockstep flag (PX4 not in lockstep: Python paces it), and on
  anything else: bytes that are not exactly such a frame (handed back in ``buf``, Python parses them
  as before), no answer within the timeout or a signal (EINTR: Python sees Ctrl-C), the peer closing,
  a socket error, a short send (the rest of the step handed back to Python to send).

The libc functions are bound as external symbols (``numba.types.ExternalFunction``), resolved in the
running process, so the kernel caches like the others; it calls no njit function of another file
(a cached kernel keeps a stale copy of such a callee: see ``_json_kernel``).
"""

# ruff: noqa: PLR0917  (numba kernels take flat arrays positionally)
from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit, types

__all__ = ["ANSWER_SIZE", "CLOSED", "DONE", "ERROR", "NO_LOCKSTEP", "PACKET", "SHORT_SEND", "TIMEOUT",
           "px4_client", "serve_steps", "warm"]

DONE, TIMEOUT, PACKET, ERROR, CLOSED, SHORT_SEND, NO_LOCKSTEP = 0, 1, 2, 3, 4, 5, 6
""":func:`serve_steps` outcomes: every step answered; no answer within the timeout (or EINTR); other
bytes in ``buf``; a socket error; the peer closed; a step only partly sent; an answer without the
lockstep flag (the last one counted)."""

ANSWER_SIZE = 12 + 81
"""A whole HIL_ACTUATOR_CONTROLS frame: MAVLink 2 header 10, payload 81, CRC 2."""
_MSG_ID = 93
_CRC_EXTRA = 47
_MSG_DONTWAIT, _MSG_NOSIGNAL = 0x40, 0x4000  # Linux
_EAGAIN, _EINTR = 11, 4

_errno: Any = types.ExternalFunction("__errno_location", types.CPointer(types.int32)())
_send: Any = types.ExternalFunction("send", types.int64(types.int32, types.voidptr, types.uint64, types.int32))
_recv: Any = types.ExternalFunction("recv", types.int64(types.int32, types.voidptr, types.uint64, types.int32))


@njit(cache=True)
def _crc_ok(b: npt.NDArray[np.uint8], n: int) -> bool:  # pragma: no cover (compiled)
    """CRC-16/MCRF4XX of bytes 1 .. n - 3 and the message's CRC extra, against the frame's last two."""
    crc = 0xFFFF
    for k in range(1, n - 1):
        x = int(b[k]) if k < n - 2 else _CRC_EXTRA
        t = (x ^ (crc & 0xFF)) & 0xFF
        t = (t ^ (t << 4)) & 0xFF
        crc = ((crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4)) & 0xFFFF
    return crc == (int(b[n - 2]) | (int(b[n - 1]) << 8))


@njit(cache=True)
def _is_answer(b: npt.NDArray[np.uint8], n: int) -> bool:  # pragma: no cover (compiled)
    return (n == ANSWER_SIZE and b[0] == 0xFD and b[1] == 81 and b[2] == 0 and b[7] == _MSG_ID and b[8] == 0
            and b[9] == 0 and _crc_ok(b, n))


@njit(nogil=True, cache=True)
def serve_steps(fd: int, wait: bool, i0: int, i1: int, first: npt.NDArray[np.uint8], wire: npt.NDArray[np.uint8],
                wend: npt.NDArray[np.int64], tlog: npt.NDArray[np.uint8], tend: npt.NDArray[np.int64],
                tlog_us: npt.NDArray[np.int64], buf: npt.NDArray[np.uint8], ctl: npt.NDArray[np.uint8],
                tlog_out: npt.NDArray[np.uint8], maps: npt.NDArray[np.float64], reject: bool, hold_disarmed: bool,
                res: npt.NDArray[np.int64]) -> int:  # pragma: no cover (compiled)
    """Play steps ``i0 .. i1 - 1`` (see the module docstring); returns the outcome.

    ``wait``: ``fd`` is blocking with a receive timeout (``SO_RCVTIMEO``), so each read waits for the
    answer; else only bytes already there are read. ``first``, when not empty, is what goes out for
    step ``i0`` instead of its slice of ``wire`` (the step's GPS, rangefinder or DVL messages before
    its own, in one write, as the Python path sends them). ``wend``/``tend``: each step's end offset in
    ``wire``/``tlog`` (the step's bytes start at the previous step's end, 0 for step 0); ``tlog_us``:
    the tlog time of each step (its answer's record gets it). Answer k (k = 0, 1, ...) leaves its
    controls[16] in ``ctl[k]`` (64 bytes, float32 little-endian).
    ``res`` receives [steps sent, steps answered, wire bytes sent, bytes left in ``buf``, tlog bytes
    written, answer records written, bytes of the last step sent], then the answers' verdicts as
    ``ChannelMap.apply`` and ``Px4Link._controls`` give them, from ``maps`` (a row per mapped setpoint:
    channel, scale, offset, min, max), ``reject`` (out of range rejects, else clamps) and
    ``hold_disarmed`` (a disarmed answer commands nothing): [rejected, disarmed, commands, clamped,
    the last command's answer index (-1: none), the last disarmed one's, the last answer armed,
    the last answer with the lockstep flag]."""
    sent = 0
    answered = 0
    nbytes = 0
    have = 0
    tpos = 0
    trec = 0
    last_sent = 0
    outcome = DONE
    flags = 0 if wait else _MSG_DONTWAIT
    n_rej = n_dis = n_cmd = n_clamp = 0
    last_cmd = last_dis = -1
    armed = lockstep = 0
    scratch = np.zeros(64, np.uint8)
    vals = scratch.view(np.float32)
    i = i0
    while i < i1:
        if i == i0 and first.shape[0] > 0:
            size = first.shape[0]
            n = _send(fd, first.ctypes, size, _MSG_DONTWAIT | _MSG_NOSIGNAL)
        else:
            a = wend[i - 1] if i > 0 else 0
            size = wend[i] - a
            n = _send(fd, wire[a:].ctypes, size, _MSG_DONTWAIT | _MSG_NOSIGNAL)
        if n != size:
            last_sent = n if n > 0 else 0
            outcome = SHORT_SEND if n >= 0 or _errno()[0] in (_EAGAIN, _EINTR) else ERROR
        if n > 0:  # (the step is out, or its first bytes are: the caller queues the rest)
            nbytes += n
            sent += 1
            last_sent = n
            ta = tend[i - 1] if i > 0 else 0
            for k in range(ta, tend[i]):  # the step's own records, as the Python path writes them first
                tlog_out[tpos] = tlog[k]
                tpos += 1
        if n != size:
            break
        # the answer: read until a whole frame is in, or something else is
        have = 0
        while True:
            got = _recv(fd, buf[have:].ctypes, buf.shape[0] - have, flags)
            if got == 0:
                outcome = CLOSED
                break
            if got < 0:
                err = _errno()[0]
                outcome = TIMEOUT if err in (_EAGAIN, _EINTR) else ERROR
                break
            have += got
            if have < ANSWER_SIZE and buf[0] == 0xFD and (have < 2 or buf[1] == 81):
                continue  # a frame still coming
            break
        if outcome != DONE:
            break
        if not _is_answer(buf, have):
            outcome = PACKET
            break
        for k in range(64):  # controls[16], float32 little-endian (the caller views them)
            ctl[answered, k] = buf[26 + k]
            scratch[k] = buf[26 + k]
        armed = 1 if buf[90] & 128 else 0
        lockstep = buf[18] & 1
        valid = True
        clamped = False
        for m in range(maps.shape[0]):
            v = np.float64(vals[int(maps[m, 0])])
            if not np.isfinite(v):
                valid = False
                break
            sp = v * maps[m, 1] + maps[m, 2]
            if sp < maps[m, 3] or sp > maps[m, 4]:
                if reject:
                    valid = False
                    break
                clamped = True
        if not valid:
            n_rej += 1
        elif hold_disarmed and not armed:
            n_dis += 1
            last_dis = answered
        else:
            n_cmd += 1
            last_cmd = answered
            if clamped:
                n_clamp += 1
        us = tlog_us[i]
        for k in range(8):  # the record: time (us, big-endian), then the frame
            tlog_out[tpos + k] = (us >> (8 * (7 - k))) & 0xFF
        tpos += 8
        for k in range(ANSWER_SIZE):
            tlog_out[tpos + k] = buf[k]
        tpos += ANSWER_SIZE
        trec += 1  # the answer's record (the step's records are counted by the caller)
        answered += 1
        have = 0
        i += 1
        if not lockstep:
            outcome = NO_LOCKSTEP
            break
    res[0] = sent
    res[1] = answered
    res[2] = nbytes
    res[3] = have
    res[4] = tpos
    res[5] = trec
    res[6] = last_sent
    res[7], res[8], res[9], res[10] = n_rej, n_dis, n_cmd, n_clamp
    res[11], res[12], res[13], res[14] = last_cmd, last_dis, armed, lockstep
    return outcome


@njit(nogil=True, cache=True)
def px4_client(fd: int, steps: int, answer: npt.NDArray[np.uint8], buf: npt.NDArray[np.uint8],
               res: npt.NDArray[np.int64]) -> int:  # pragma: no cover (compiled)
    """The benchmark's PX4 stand-in, as cheap as a client can be: read the simulator's stream (``fd``
    blocking, with a receive timeout) frame by frame and answer each HIL_SENSOR with ``answer`` (one
    prebuilt HIL_ACTUATOR_CONTROLS), ``steps`` times. ``res`` receives [steps answered, frames read,
    bytes skipped that start no frame]. Returns 0, or -1 when the stream ended or went quiet first."""
    have = 0
    answered = 0
    frames = 0
    skipped = 0
    while answered < steps:
        got = _recv(fd, buf[have:].ctypes, buf.shape[0] - have, 0)
        if got <= 0:
            break
        have += got
        k = 0
        sensor = False
        while have - k >= 12:
            if buf[k] != 0xFD:
                k += 1
                skipped += 1
                continue
            flen = 12 + int(buf[k + 1]) + (13 if buf[k + 2] & 1 else 0)
            if have - k < flen:
                break
            if buf[k + 7] == 107 and buf[k + 8] == 0 and buf[k + 9] == 0:  # HIL_SENSOR
                sensor = True
            frames += 1
            k += flen
        for m in range(k, have):  # what is left of a frame still coming, to the front
            buf[m - k] = buf[m]
        have -= k
        if sensor:
            _send(fd, answer.ctypes, answer.shape[0], _MSG_NOSIGNAL)
            answered += 1
    res[0] = answered
    res[1] = frames
    res[2] = skipped
    return 0 if answered >= steps else -1


def warm() -> None:
    """Load (or, once after an install, compile) the kernel before PX4's first step."""
    z = np.zeros(256, np.uint8)
    e = np.zeros(1, np.int64)
    # no steps: returns at once, no call into the C library
    serve_steps(-1, False, 0, 0, z[:0], z, e, z, e, e, z, np.zeros((1, 64), np.uint8), z, np.zeros((1, 5)), False, True,
                np.zeros(15, np.int64))
