"""Fixtures shared by the instrument codec tests: the seeded mutation fuzz loop, run cheaply.

Generating 100,000 mutations costs ~4 s, more than parsing them, so each test module builds its
mutated inputs once (from a corpus mixing every format of that module) and feeds the same inputs to
every parser and strict decoder of the module: each parser still sees 100,000 seeded inputs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pytest

from hil_bridge.codecs.fuzz import mutations
from hil_bridge.errors import DecodeError

FUZZ_N = 100_000


class Fuzzer:
    """Feeds a fixed list of mutated inputs to long-lived push parsers and to strict decoders."""

    def __init__(self, corpus: Sequence[bytes], seed: int) -> None:
        self.inputs = list(mutations(corpus, FUZZ_N, seed))
        # random chunk sizes 1-64, as fuzz_parser uses, drawn once
        self.chunks = np.random.default_rng(seed + 1).integers(1, 65, 4 * FUZZ_N).tolist()

    def parser(self, make_parser: Callable[[], Any]) -> tuple[int, Any]:
        """Feed every input in chunks to ONE parser; any exception propagates. Returns (messages, parser)."""
        p = make_parser()
        msgs = 0
        k = 0
        chunks = self.chunks
        for data in self.inputs:
            i = 0
            while i < len(data):
                step = chunks[k % len(chunks)]
                k += 1
                msgs += len(p.feed(data[i : i + step]))
                i += step
        return msgs, p

    def decoder(self, decode: Callable[[bytes], object]) -> tuple[int, int]:
        """Strict decode of every input: only DecodeError may escape. Returns (decoded, rejected)."""
        ok = bad = 0
        for data in self.inputs:
            try:
                decode(data)
                ok += 1
            except DecodeError:
                bad += 1
        return ok, bad


@pytest.fixture(scope="module")
def make_fuzzer() -> Callable[[Sequence[bytes], int], Fuzzer]:
    cache: dict[tuple[tuple[bytes, ...], int], Fuzzer] = {}

    def make(corpus: Sequence[bytes], seed: int) -> Fuzzer:
        key = (tuple(corpus), seed)
        if key not in cache:
            cache[key] = Fuzzer(corpus, seed)
        return cache[key]

    return make


def bit_flips(data: bytes, start: int, stop: int) -> list[bytes]:
    """Every single-bit corruption of ``data[start:stop]``."""
    out = []
    for i in range(start, stop):
        for b in range(8):
            c = bytearray(data)
            c[i] ^= 1 << b
            out.append(bytes(c))
    return out


@pytest.fixture(scope="session")
def flips() -> Callable[[bytes, int, int], list[bytes]]:
    return bit_flips
