"""A seeded mutation fuzzer for push parsers and strict decoders.

Hypothesis is for properties; this loop is for volume (100,000 inputs in CI per parser, more from
``tools/fuzz_parsers.py``). Every input is built from a seed corpus by bit flips, byte changes,
insertions, deletions, truncations, splices and random bytes; it is fed in random chunk sizes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from hil_bridge.codecs.base import PushParser
from hil_bridge.errors import DecodeError

__all__ = ["FuzzReport", "fuzz_decoder", "fuzz_parser", "mutations"]


def mutations(corpus: Sequence[bytes], n: int, seed: int) -> Iterator[bytes]:
    """``n`` inputs mutated from ``corpus`` (reproducible for a seed)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        base = bytearray(corpus[int(rng.integers(len(corpus)))])
        op = int(rng.integers(8))
        for _ in range(1 + int(rng.integers(3))):
            ln = len(base)
            if op == 0 and ln:  # flip one bit
                i = int(rng.integers(ln))
                base[i] ^= 1 << int(rng.integers(8))
            elif op == 1 and ln:  # replace a byte
                base[int(rng.integers(ln))] = int(rng.integers(256))
            elif op == 2:  # insert bytes
                i = int(rng.integers(ln + 1))
                base[i:i] = rng.integers(0, 256, int(rng.integers(1, 8)), dtype=np.uint8).tobytes()
            elif op == 3 and ln:  # delete a run
                i = int(rng.integers(ln))
                del base[i : i + int(rng.integers(1, 8))]
            elif op == 4 and ln:  # truncate
                del base[int(rng.integers(ln)) :]
            elif op == 5:  # splice with another corpus entry
                other = corpus[int(rng.integers(len(corpus)))]
                i = int(rng.integers(len(base) + 1))
                j = int(rng.integers(len(other) + 1))
                base = base[:i] + bytearray(other[j:])
            elif op == 6:  # pure random bytes
                base = bytearray(rng.integers(0, 256, int(rng.integers(0, 128)), dtype=np.uint8).tobytes())
            elif ln:  # interesting values at a random place
                i = int(rng.integers(ln))
                base[i] = (0x00, 0xFF, 0x7F, 0x80, ord("$"), ord("*"), ord(","), 0x0A)[int(rng.integers(8))]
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
    rng = np.random.default_rng(seed + 1)
    parser = make_parser()
    msgs = 0
    for data in mutations(corpus, n, seed):
        i = 0
        while i < len(data):
            k = 1 + int(rng.integers(64))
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
