"""Fuzzing the RDI parsers and strict decoders, and single-bit corruption of checksummed PD0/PD4/PD5.

100,000 seeded mutated inputs per parser (a long-lived push parser, random chunk sizes) and per strict
decoder: nothing but DecodeError may escape ``decode`` and ``feed`` never raises. The corpus is real
captures and our own encodings, so mutations land on realistic headers, offsets and checksums.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hil_bridge.codecs import rdi_ascii, rdi_pd0, rdi_pd45
from hil_bridge.codecs.fuzz import fuzz_decoder, fuzz_parser
from hil_bridge.errors import DecodeError
from sim_core.samples import DvlSample

N = 100_000
SAMPLE = DvlSample(
    t_ns=0, utc_ns=1_700_000_000_000_000_000, ensemble=70_000, bottom_valid=True,
    beam_ranges_m=(20.0, 21.0, 22.0, 23.0), bt_vel_earth=(0.5, -0.2, 0.01, 0.0), bt_vel_ship=(0.1, 0.5, 0.0, 0.0),
    bt_vel_instrument=(0.1, 0.5, 0.0, 0.0), cell_velocities=((0.1, 0.2, 0.0, 0.01), (math.nan,) * 4),
    heading_deg=123.4, pitch_deg=-5.0, roll_deg=2.0, temperature_c=8.0, pressure_dbar=50.0,
    distance_made_good_earth_m=(10.0, -5.0, 0.0), altitude_m=20.0, time_since_bottom_s=0.0,
)


def _pd0_corpus(real_data: Path) -> list[bytes]:
    # one ensemble per real layout (bigger inputs only slow the shared harness's chunked feeding down)
    corpus = []
    for name in ("adcp_auv_3.pd0", "LB180210_3_corrupted.PD0"):
        corpus.append(rdi_pd0.make_parser().feed((real_data / "pd0" / name).read_bytes())[0].raw)
    for variant in rdi_pd0.VARIANTS:
        corpus.append(rdi_pd0.encode_pd0(SAMPLE, rdi_pd0.Options(variant=variant, cells=2)))
    return corpus


def test_pd0_fuzz(real_data: Path) -> None:
    corpus = _pd0_corpus(real_data)
    rep = fuzz_parser(rdi_pd0.make_parser, corpus, N, seed=1)
    # the corpus is valid: some mutants (truncations after a whole ensemble, splices) still parse, most not
    assert 0 < rep.messages < N and rep.errors > 0
    dec = fuzz_decoder(rdi_pd0.decode, corpus, N, seed=2)
    assert dec.errors > N // 2 and dec.messages + dec.errors == N


def test_pd45_fuzz() -> None:
    o = rdi_pd45.Options()
    corpus = [rdi_pd45.encode_pd4(SAMPLE, o), rdi_pd45.encode_pd5(SAMPLE, o)]
    rep = fuzz_parser(rdi_pd45.make_parser, corpus, N, seed=3)
    assert 0 < rep.messages < N and rep.errors > 0
    dec = fuzz_decoder(rdi_pd45.decode, corpus, N, seed=4)
    assert dec.errors > N // 2


def test_pd6_fuzz() -> None:
    corpus = [rdi_ascii.encode_line(k, SAMPLE, rdi_ascii.Options(padding=p)) for k in rdi_ascii.LINES
              for p in ("space", "zero")]
    rep = fuzz_parser(rdi_ascii.make_parser, corpus, N, seed=5)
    assert 0 < rep.messages < N and rep.errors > 0
    dec = fuzz_decoder(rdi_ascii.decode, corpus, N, seed=6)
    assert dec.errors > 0 and dec.messages > 0


def _flips(data: bytes) -> list[bytes]:
    out = []
    for i in range(len(data)):
        for b in range(8):
            m = bytearray(data)
            m[i] ^= 1 << b
            out.append(bytes(m))
    return out


@pytest.mark.parametrize("variant", ["workhorse", "explorer_fw34", "explorer_dvl_fw19"])
def test_pd0_every_single_bit_flip_is_rejected(variant: str) -> None:
    """Every bit of [0, nbytes) and of the checksum: nbytes, the offset table and the IDs included.

    A sum checksum changes by +-2^k (k < 8) for one flipped bit, never by a multiple of 65536; a flip in
    nbytes or an offset moves or breaks the frame instead, which the length and offset checks reject.
    """
    good = rdi_pd0.encode_pd0(SAMPLE, rdi_pd0.Options(variant=variant, cells=2))
    for bad in _flips(good):
        with pytest.raises(DecodeError):
            rdi_pd0.decode(bad)
        parser = rdi_pd0.make_parser()
        assert parser.feed(bad) == []  # never a message (and never an exception)
        parser.flush()
        # the parser resynchronises: a good ensemble right after the corrupted one still parses, unless
        # the corrupted nbytes claims more bytes than have arrived (then it legitimately waits for them)
        got = [m.raw for m in rdi_pd0.make_parser().feed(bad + good)]
        claimed = (bad[2] | bad[3] << 8) + 2 if bad[:2] == b"\x7f\x7f" else 0
        waiting = len(bad) + len(good) < claimed <= rdi_pd0.Options().max_ensemble_bytes + 2
        assert got == ([] if waiting else [good])


def test_pd0_real_ensemble_every_bit_flip_is_rejected(real_data: Path) -> None:
    """The same over a real 6-block ensemble (the unknown 0x2000 block and the 46-byte leader included)."""
    good = (real_data / "pd0" / "adcp_auv_3.pd0").read_bytes()[:432]
    rdi_pd0.decode(good)  # the unflipped ensemble is valid
    for bad in _flips(good):
        with pytest.raises(DecodeError):
            rdi_pd0.decode(bad)
        assert rdi_pd0.make_parser().feed(bad) == []


@pytest.mark.parametrize("encode", [rdi_pd45.encode_pd4, rdi_pd45.encode_pd5])
def test_pd45_every_single_bit_flip_is_rejected(encode: object) -> None:
    assert callable(encode)
    good = encode(SAMPLE, rdi_pd45.Options())
    for bad in _flips(good):
        with pytest.raises(DecodeError):
            rdi_pd45.decode(bad)
        assert rdi_pd45.make_parser().feed(bad) == []
