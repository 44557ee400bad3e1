#!/usr/bin/env python3
"""Fuzz every registered parser: N mutated inputs each, seeded; nothing but DecodeError may escape.

    python tools/fuzz_parsers.py [--n 1000000] [--seed 0] [--only PROTOCOL ...]

For each protocol of the codec registry the corpus is every message its encoders write for the
canned dive's representative samples (with the codec's default options and with the options of each
shipped instrument profile that uses it). Each protocol gets N inputs through one long-lived push
parser (fed in random chunks: ``feed`` must never raise) and N through the strict ``decode`` (only
:class:`~hil_bridge.errors.DecodeError` may escape). Prints the counts per protocol; exits 1 if any
other exception escaped (and prints the input that raised it), 0 otherwise.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from hil_bridge.codecs.fuzz import fuzz_decoder, fuzz_parser, mutations
from hil_bridge.codecs.registry import Codec, default_registry
from hil_bridge.errors import DecodeError

__all__ = ["FuzzOutcome", "corpus_for", "frame_corpus_for", "fuzz_codec", "fuzz_frames", "main"]


@dataclass
class FuzzOutcome:
    protocol: str
    corpus: int
    parser_messages: int = 0
    parser_errors: int = 0
    decoded: int = 0
    rejected: int = 0
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0


def corpus_for(codec: Codec) -> list[bytes]:
    """Every message the codec's encoders write for the representative samples, under each option set."""
    from hil_bridge.emit.canned_dive import example_samples
    from hil_bridge.instruments import InstrumentProfileError, load_instrument, shipped_instrument_paths

    samples = example_samples()
    option_sets: list[Any] = [codec.default_options()]
    for path in shipped_instrument_paths():
        try:
            prof = load_instrument(path)
        except InstrumentProfileError:
            continue
        if prof.protocol == codec.name:
            option_sets.append(prof.options)
    out: list[bytes] = []
    for options in option_sets:
        for message, enc in codec.encoders.items():
            sample = samples.get(codec.sample_types[message])
            if sample is None:
                continue
            data = enc(sample, options)
            if isinstance(data, bytes | bytearray):
                out.append(bytes(data))
    # two messages back to back exercise the parsers' resynchronisation
    if len(out) > 1:
        out.append(out[0] + out[-1])
    return out


def frame_corpus_for(codec: Codec) -> list[list[Any]]:
    """For CAN codecs (encoders return python-can frames): every message's frames."""
    from hil_bridge.emit.canned_dive import example_samples

    samples = example_samples()
    options = codec.default_options()
    out: list[list[Any]] = []
    for message, enc in codec.encoders.items():
        sample = samples.get(codec.sample_types[message])
        if sample is not None:
            data = enc(sample, options)
            if isinstance(data, list | tuple):
                out.append(list(data))
    return out


def fuzz_frames(codec: Codec, corpus: Sequence[Sequence[Any]], n: int, seed: int) -> FuzzOutcome:
    """Mutate CAN frames (identifier bits, payload bytes, lengths, order) into one parser and the decoder."""
    import can
    import numpy as np

    rng = np.random.default_rng(seed)
    res = FuzzOutcome(codec.name, len(corpus))
    parser: Any = codec.make_parser()
    # lazily generated: as many payload mutations as frames need (a message may be several frames)
    payloads = iter(mutations([bytes(f.data) for msg in corpus for f in msg], 16 * n, seed))
    for _ in range(n):
        base = corpus[int(rng.integers(len(corpus)))]
        frames = []
        for f in base:
            arb = f.arbitration_id
            if rng.random() < 0.2:
                arb ^= 1 << int(rng.integers(29))
            data = bytes(f.data)
            if rng.random() < 0.5:
                data = next(payloads)[:8]
            frames.append(can.Message(arbitration_id=arb, data=data, is_extended_id=True))
        if len(frames) > 1 and rng.random() < 0.3:
            rng.shuffle(frames)
        try:
            res.parser_messages += len(parser.feed(frames))
        except Exception as exc:
            res.failures.append(f"feed raised {type(exc).__name__}: {exc} on {frames!r}")
            break
        try:
            codec.decode(frames)
            res.decoded += 1
        except DecodeError:
            res.rejected += 1
        except Exception as exc:
            res.failures.append(f"decode raised {type(exc).__name__}: {exc} on {frames!r}")
            break
    res.parser_errors = parser.stats.error_count
    return res


def fuzz_codec(codec: Codec, n: int, seed: int) -> FuzzOutcome:
    """``n`` mutated inputs through a long-lived parser and ``n`` through the strict decode."""
    t0 = time.perf_counter()
    corpus = corpus_for(codec)
    if not corpus:
        frames = frame_corpus_for(codec)
        res = fuzz_frames(codec, frames, n, seed) if frames else FuzzOutcome(codec.name, 0)
        res.seconds = time.perf_counter() - t0
        return res
    res = FuzzOutcome(codec.name, len(corpus))
    try:
        rep = fuzz_parser(codec.make_parser, corpus, n, seed)
        res.parser_messages, res.parser_errors = rep.messages, rep.errors
    except Exception as exc:  # the point of the tool: report anything a parser lets escape
        res.failures.append(f"make_parser().feed raised {type(exc).__name__}: {exc}\n{traceback.format_exc()}")
    try:
        rep = fuzz_decoder(codec.decode, corpus, n, seed)
        res.decoded, res.rejected = rep.messages, rep.errors
    except Exception as exc:
        # find the input that raised, for the report
        bad = _first_raising(codec, corpus, n, seed)
        res.failures.append(f"decode raised {type(exc).__name__}: {exc} on input {bad!r}")
    res.seconds = time.perf_counter() - t0
    return res


def _first_raising(codec: Codec, corpus: Sequence[bytes], n: int, seed: int) -> bytes | None:
    for data in mutations(corpus, n, seed):
        try:
            codec.decode(data)
        except DecodeError:
            pass
        except Exception:
            return data
    return None


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="mutated inputs per parser and per decoder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", action="append", metavar="PROTOCOL", help="fuzz only this protocol (repeatable)")
    args = ap.parse_args(argv)
    reg = default_registry()
    if reg.broken:
        for mod, why in reg.broken.items():
            print(f"not loaded: {mod}: {why}", file=sys.stderr)
    names = args.only or reg.names()
    failed = False
    print(f"{'protocol':28s} {'corpus':>6s} {'msgs':>9s} {'errors':>9s} {'decoded':>9s} {'rejected':>9s} {'s':>7s}")
    for name in names:
        try:
            codec = reg.get(name)
        except Exception as exc:
            print(exc, file=sys.stderr)
            return 2
        res = fuzz_codec(codec, args.n, args.seed)
        print(f"{res.protocol:28s} {res.corpus:6d} {res.parser_messages:9d} {res.parser_errors:9d} "
              f"{res.decoded:9d} {res.rejected:9d} {res.seconds:7.1f}", flush=True)
        if res.corpus == 0:
            print(f"  {name}: nothing to fuzz (no encoder output for the example samples)", flush=True)
        for f in res.failures:
            failed = True
            print(f"  FAIL {name}: {f}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
