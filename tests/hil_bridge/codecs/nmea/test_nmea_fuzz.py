"""Fuzzing the NMEA parser and strict decoder, and every single-bit corruption of every golden sentence.

The mutation loop (hil_bridge.codecs.fuzz) builds 100,000 inputs from a corpus of our golden sentences,
real receiver lines (long LF-only RTK ones included) and binary GPS bytes: ``feed`` must never raise, and
``decode`` may raise nothing but DecodeError. Then every bit of every checksummed byte, of the ``$``, of
the ``*`` and of the two checksum digits is flipped: each corruption is rejected.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from nmea_helpers import xor_checksum
from test_nmea_golden import GOLDEN, Golden

from hil_bridge.codecs import nmea0183 as nm
from hil_bridge.codecs.fuzz import fuzz_decoder, fuzz_parser
from hil_bridge.codecs.nmea_framing import checksum
from hil_bridge.errors import DecodeError

N = 100_000


def corpus(real_data: Path) -> list[bytes]:
    lines = [g.wire for g in GOLDEN]
    for name in ("nmea-fuzzy-cases.log", "garmin48.log", "bu353-glonass.log"):
        lines += [ln + b"\n" for ln in (real_data / "nmea" / name).read_bytes().splitlines()[-12:]]
    lines.append((real_data / "nmea" / "binary" / "ublox-neo-m8n.log").read_bytes()[-300:])
    lines.append((real_data / "nmea" / "malformed" / "pygpsdata-mixed.log").read_bytes()[:400])
    return lines


def test_push_parser_never_raises_on_100k_mutated_inputs(real_data: Path) -> None:
    parsers: list[nm.NmeaParser] = []

    def make() -> nm.NmeaParser:
        parsers.append(nm.make_parser())
        return parsers[-1]

    report = fuzz_parser(make, corpus(real_data), N, seed=4)
    (p,) = parsers
    assert report.inputs == N
    # nearly every mutation breaks its sentence (90,383 errors with this seed), yet untouched sentences of
    # multi-sentence entries and lucky splices still parse (1,860): the loop really exercised both paths
    assert report.messages > 1000 and report.errors > 50_000, report
    assert p.stats.bytes_in > N * 10
    # the error reasons are a fixed vocabulary: framing reasons plus "<type>: bad <field>" / "too few
    # fields" per sentence type, never the field text, so the Counter stays bounded (~12 x 15 at most)
    assert len(p.stats.errors) < 200, sorted(p.stats.errors)
    assert all(len(reason) < 40 for reason in p.stats.errors), sorted(p.stats.errors)


def test_strict_decode_raises_only_decode_error_on_100k_mutated_inputs(real_data: Path) -> None:
    report = fuzz_decoder(nm.decode, corpus(real_data), N, seed=5)
    # 99,409 rejected and 591 decoded with this seed: both outcomes occur in volume
    assert report.inputs == N and report.errors > N // 2 and report.messages > 100, report


def corruptions(wire: bytes) -> list[tuple[int, int, bytes]]:
    """(position, bit, corrupted line) for every bit from the ``$`` to the last checksum digit."""
    end = len(wire) - 2  # CR LF excluded: the line ending is framing, not checksummed content
    out = []
    for i in range(end):
        for bit in range(8):
            bad = bytearray(wire)
            bad[i] ^= 1 << bit
            out.append((i, bit, bytes(bad)))
    return out


@pytest.mark.parametrize("g", GOLDEN, ids=lambda g: g.wire.split(b",")[0].decode() + "-" + g.wire[-5:-3].decode())
def test_every_single_bit_corruption_is_rejected(g: Golden) -> None:
    wire = g.wire
    star = wire.rindex(b"*")
    good = nm.decode(wire, g.options)
    n = 0
    for i, bit, bad in corruptions(wire):
        if 0 < i < star:
            # a body flip may make another valid-looking byte ('.' -> '*', ',' -> '$', 'M' -> CR), but the
            # XOR over the body always changes by exactly that bit, so the checksum cannot still match
            assert checksum(bad[1:star]) == xor_checksum(wire) ^ (1 << bit)
        with pytest.raises(DecodeError):
            nm.decode(bad, g.options)
        # the push parser rejects it too, and still finds the good sentence right after it
        p = nm.make_parser(g.options)
        msgs = p.feed(bad + wire)
        assert [m.raw for m in msgs] == [good.raw], (i, bit, bad)
        assert p.stats.error_count + p.stats.bytes_dropped > 0
        n += 1
    assert n == 8 * (len(wire) - 2)
