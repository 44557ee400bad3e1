"""A seeded mutation fuzzer for push parsers and strict decoders.

Hypothesis is for properties; this loop is for volume (100,000 inputs in CI per parser, more from
``tools/fuzz_parsers.py``). Every input is built from a seed corpus by bit flips, byte changes,
insertions, deletions, truncations, splices and random bytes; it is fed in random chunk sizes.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from hil_bridge.codecs.base import PushParser
from hil_bridge.errors import DecodeError

__all__ = ["FuzzReport", "fuzz_decoder", "fuzz_parser", "mutations"]


def mutations(corpus: Sequence[bytes], n: int, seed: int) -> Iterator[bytes]:
    """``n`` inputs mutated from ``corpus`` (reproducible for a seed).

    ``random.Random`` rather than numpy: the loop draws a handful of small integers per input, where
    numpy's per-call overhead (about a microsecond) would cost more than the parsers under test.
    """
    rng = random.Random(seed)
    rand = rng.randrange
    k = len(corpus)
    special = (0x00, 0xFF, 0x7F, 0x80, ord("$"), ord("*"), ord(","), 0x0A)
    for _ in range(n):
        base = bytearray(corpus[rand(k)])
        op = rand(8)
        for _ in range(1 + rand(3)):
            ln = len(base)
            if op == 0 and ln:  # flip one bit
                base[rand(ln)] ^= 1 << rand(8)
            elif op == 1 and ln:  # replace a byte
                base[rand(ln)] = rand(256)
            elif op == 2:  # insert bytes
                i = rand(ln + 1)
                base[i:i] = rng.randbytes(1 + rand(7))
            elif op == 3 and ln:  # delete a run
                i = rand(ln)
                del base[i : i + 1 + rand(7)]
            elif op == 4 and ln:  # truncate
                del base[rand(ln) :]
            elif op == 5:  # splice with another corpus entry
                other = corpus[rand(k)]
                base = base[: rand(len(base) + 1)] + bytearray(other[rand(len(other) + 1) :])
            elif op == 6:  # pure random bytes
                base = bytearray(rng.randbytes(rand(128)))
            elif ln:  # interesting values at a random place
                base[rand(ln)] = special[rand(8)]
        yield bytes(base)


@dataclass
class FuzzReport:
    inputs: int
    messages: int
    errors: int


def fuzz_parser(
    make_parser: Callable[[], PushParser[object]], corpus: Sequence[bytes], n: int, seed: int
) -> FuzzReport:
    """Feed ``n`` mutated inputs, in random chunks, to one long-lived parser (resynchronisation included).

    Any exception escaping ``feed`` propagates: push parsers must never raise on bad bytes.
    """
    rand = random.Random(seed + 1).randrange
    parser = make_parser()
    msgs = 0
    for data in mutations(corpus, n, seed):
        i = 0
        while i < len(data):
            k = 1 + rand(64)
            msgs += len(parser.feed(data[i : i + k]))
            i += k
    return FuzzReport(n, msgs, parser.stats.error_count)


def fuzz_decoder(decode: Callable[[bytes], object], corpus: Sequence[bytes], n: int, seed: int) -> FuzzReport:
    """Call a strict ``decode(bytes)`` on ``n`` mutated inputs: only :class:`DecodeError` may escape."""
    ok = errors = 0
    for data in mutations(corpus, n, seed):
        try:
            decode(data)
            ok += 1
        except DecodeError:
            errors += 1
    return FuzzReport(n, ok, errors)
