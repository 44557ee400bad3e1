"""The fast PD0 sample encoder (``encode_pd0``) against the table-driven re-encoder and its own past bytes.

Two proofs that the speed work changed no byte:

* ``encode_ensemble(decode(encode_pd0(s, o))) == encode_pd0(s, o)`` over hypothesis samples, for every
  variant, frame, block order and length override: the bytes the precompiled fast path writes are the
  bytes the ONE table per block writes from the decoded fields.
* a seeded corpus of 3000 (sample, options) pairs, edges included (nan, +-inf, -0.0, values past every
  field's range, exact half quanta, bad beams, missing and extra cells), hashes to the SHA-256 recorded
  from the encoder before the speed work (commit 122a056). A deliberate wire change must update it and
  say why in its commit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_bridge.codecs import rdi_pd0
from sim_core.samples import DvlSample

NAN, INF = math.nan, math.inf
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# ------------------------------------------------------------------------------------------ hypothesis

wild = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-40.0, 40.0),
    st.sampled_from([NAN, INF, -INF, -0.0, 0.0005, -0.0005, 0.0015, 32.767, -32.767, 32.7675, -32.7675]),
)
vec4 = st.tuples(wild, wild, wild, wild)
# any order and subset, but always with the fixed leader: the decoder needs its cell count
block_orders = st.permutations([b for b in rdi_pd0.BLOCK_NAMES if b != "fixed"]).flatmap(
    lambda p: st.tuples(st.integers(0, len(p)), st.integers(0, len(p))).map(
        lambda kj: (*p[: kj[0]][: kj[1]], "fixed", *p[: kj[0]][kj[1] :])
    )
)


@st.composite
def cases(draw: st.DrawFn) -> tuple[DvlSample, rdi_pd0.Options]:
    frame = draw(st.sampled_from(rdi_pd0.FRAMES))
    cells = draw(st.integers(1, 40))
    blocks = draw(st.one_of(st.just(rdi_pd0.Options.blocks), block_orders))
    o = rdi_pd0.Options(
        variant=draw(st.sampled_from(list(rdi_pd0.VARIANTS))), coord_frame=frame, cells=cells, blocks=blocks,
        pitch_sign=draw(st.sampled_from([1, -1])), roll_sign=draw(st.sampled_from([1, -1])),
        variable_leader_bytes=draw(st.sampled_from([None, 46, 60, 65, 77])),
        bottom_track_bytes=draw(st.sampled_from([None, 81, 85])),
        reserved_bytes=draw(st.sampled_from([None, 0, 2])),
        echo_counts=draw(st.integers(0, 255)), correlation_counts=draw(st.integers(0, 255)),
    )
    bt = draw(vec4)
    s = DvlSample(
        t_ns=0, utc_ns=draw(st.integers(-(2**62), 2**62)), ensemble=draw(st.integers(0, 2**30)),
        bottom_valid=draw(st.booleans()), beam_ranges_m=draw(st.tuples(*[st.floats() | st.floats(0, 700)] * 4)),
        bt_vel_beam=bt, bt_vel_instrument=bt, bt_vel_ship=bt, bt_vel_earth=bt, cell_frame=frame,
        cell_velocities=tuple(draw(st.lists(vec4, max_size=cells + 2))),
        heading_deg=draw(st.floats() | st.floats(-720, 720)), pitch_deg=draw(st.floats()),
        roll_deg=draw(st.floats()), depth_m=draw(st.floats()), temperature_c=draw(st.floats()),
        salinity_psu=draw(st.floats()), sound_speed_m_s=draw(st.floats()), pressure_dbar=draw(st.floats()),
    )
    return s, o


@pytest.mark.filterwarnings("error::RuntimeWarning")  # huge cell velocities saturate, they do not overflow
@SETTINGS
@given(case=cases())
def test_fast_encoder_writes_the_table_bytes(case: tuple[DvlSample, rdi_pd0.Options]) -> None:
    s, o = case
    raw = rdi_pd0.encode_pd0(s, o)
    e = rdi_pd0.decode(raw)  # checksum verified here
    assert rdi_pd0.encode_ensemble(e) == raw
    assert e.block_ids == tuple(rdi_pd0.BLOCK_NAMES[b] for b in o.blocks)


@SETTINGS
@given(data=st.binary(max_size=3000))
def test_checksum_is_the_byte_sum(data: bytes) -> None:
    """The chunked checksum equals the plain definition (sum of the bytes mod 65536) at every length."""
    assert rdi_pd0.checksum(data) == sum(data) % 65536
    assert rdi_pd0.checksum(memoryview(data)) == sum(data) % 65536


def test_checksum_of_all_ones_past_a_chunk() -> None:
    """0xFF bytes are the worst case of every chunk sum: 256, 257 and 5000 of them, mod 65536."""
    for n in (255, 256, 257, 512, 513, 5000):
        assert rdi_pd0.checksum(b"\xff" * n) == 255 * n % 65536


# ------------------------------------------------------------------------------------ recorded corpus

CORPUS_SHA256 = "4b6434d9eda29f64acccf8321a60f01b20c6593651dad70f82d5998c4d642b8f"
"""SHA-256 of the corpus below as written by the encoder of commit 122a056 (before the speed work)."""


def _value(r: random.Random, scale: float) -> float:
    k = r.random()
    if k < 0.06:
        return r.choice([NAN, INF, -INF, -0.0, 0.0])
    if k < 0.12:  # exact half quanta and the saturation edges of every scale in the tables
        q = r.choice([0.001, 0.01, 0.1, 1.0])
        return (r.randrange(-40000, 40000) + 0.5) * q
    if k < 0.16:
        return r.choice([1e300, -1e300, 2.0**31, 655.35, 655.36, 327.67, 327.68, 32.767, 32.768, 6553.5])
    return (r.random() * 2 - 1) * scale


def _corpus_case(r: random.Random) -> tuple[DvlSample, rdi_pd0.Options]:
    frame = r.choice(rdi_pd0.FRAMES)
    cells = r.choice([20, 20, 20, 1, 2, 5, 8, 32, 33, 40])  # 33+: the whole-body checksum path
    blocks = rdi_pd0.Options.blocks
    if r.random() < 0.3:
        names = list(rdi_pd0.BLOCK_NAMES)
        r.shuffle(names)
        blocks = tuple(names[: r.randrange(1, len(names) + 1)])
    o = rdi_pd0.Options(
        variant=r.choice(list(rdi_pd0.VARIANTS)), coord_frame=frame, cells=cells, blocks=blocks,
        pitch_sign=r.choice([1, -1]), roll_sign=r.choice([1, -1]),
        variable_leader_bytes=r.choice([None, None, 46, 60, 65, 77]),
        bottom_track_bytes=r.choice([None, None, 81, 85]), reserved_bytes=r.choice([None, None, 0, 2]),
        echo_counts=r.randrange(256), correlation_counts=r.randrange(256),
        bt_correlation_counts=r.randrange(256), bt_amplitude_counts=r.randrange(256), bt_pings=r.randrange(9),
    )
    p_bad = r.choice([0.0, 0.0, 0.05, 0.5])

    def vel() -> float:
        return NAN if r.random() < p_bad else _value(r, 3.0)

    def vec() -> tuple[float, float, float, float]:
        return (vel(), vel(), vel(), vel())

    def rng() -> float:
        return NAN if r.random() < p_bad else abs(_value(r, 800.0))

    ncell = r.choice([cells, cells, cells, 0, max(cells - 3, 0), cells + 2])
    s = DvlSample(
        t_ns=0, utc_ns=r.randrange(-(10**18), 8 * 10**18), ensemble=r.randrange(2**26),
        bottom_valid=r.random() < 0.85, beam_ranges_m=(rng(), rng(), rng(), rng()), bt_vel_beam=vec(),
        bt_vel_instrument=vec(), bt_vel_ship=vec(), bt_vel_earth=vec(), cell_frame=frame,
        cell_velocities=tuple(vec() for _ in range(ncell)),
        heading_deg=_value(r, 400.0), pitch_deg=_value(r, 90.0), roll_deg=_value(r, 90.0),
        depth_m=_value(r, 7000.0), temperature_c=_value(r, 40.0), salinity_psu=_value(r, 40.0),
        sound_speed_m_s=_value(r, 1600.0), pressure_dbar=_value(r, 7000.0),
    )
    return s, o


def corpus_digest(n: int = 3000, seed: int = 20261213) -> str:
    r = random.Random(seed)
    h = hashlib.sha256()
    for _ in range(n):
        s, o = _corpus_case(r)
        h.update(rdi_pd0.encode_pd0(s, o))
    return h.hexdigest()


def test_corpus_bytes_unchanged_by_the_speed_work() -> None:
    assert corpus_digest() == CORPUS_SHA256


def test_plan_is_per_options_object_and_options_stay_equal() -> None:
    """The plan memo lives on the options object and does not leak into equality or hashing."""
    o = rdi_pd0.Options(cells=20)
    s = DvlSample(t_ns=0, utc_ns=0, ensemble=1, bottom_valid=True)
    first = rdi_pd0.encode_pd0(s, o)
    assert rdi_pd0.encode_pd0(s, o) == first
    assert o == rdi_pd0.Options(cells=20) and hash(o) == hash(rdi_pd0.Options(cells=20))
    assert rdi_pd0.encode_pd0(s, dataclasses.replace(o)) == first


def test_finite_values_that_overflow_when_scaled_saturate() -> None:
    """1e307 m is finite but 1e307 * 100 is inf: such a value saturates (it raised OverflowError before)."""
    s = DvlSample(t_ns=0, utc_ns=0, ensemble=1, bottom_valid=True, beam_ranges_m=(1e307, 1.0, 2.0, 3.0),
                  depth_m=1e308, pressure_dbar=-1e308, temperature_c=1e307)
    e = rdi_pd0.decode(rdi_pd0.encode_pd0(s, rdi_pd0.Options(variant="workhorse")))
    assert e.bottom_track is not None and e.variable is not None
    assert e.bottom_track.range_cm[0] == 0xFFFFFF and e.bottom_track.range_cm[1:] == (100, 200, 300)
    assert e.variable.depth_m == 6553.5 and e.variable.temperature_c == 327.67
    assert e.variable.pressure_dbar == -(2**31) * 0.001


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_huge_cell_velocities_saturate_silently() -> None:
    """1e308 m/s * 1000 overflowed to inf (a RuntimeWarning) before the clip; now it clips first: same bytes."""
    o = rdi_pd0.Options(coord_frame="earth", cells=2)
    base = dict(t_ns=0, utc_ns=0, ensemble=1, bottom_valid=True, beam_ranges_m=(10.0,) * 4,
                bt_vel_beam=(0.0,) * 4, bt_vel_instrument=(0.0,) * 4, bt_vel_ship=(0.0,) * 4,
                bt_vel_earth=(0.0,) * 4, cell_frame="earth", heading_deg=0.0, pitch_deg=0.0, roll_deg=0.0,
                depth_m=10.0, temperature_c=5.0, salinity_psu=35.0, sound_speed_m_s=1480.0, pressure_dbar=10.0)
    huge = DvlSample(**base, cell_velocities=((1e308, -1e308, 33.0, -40.0),) * 2)  # type: ignore[arg-type]
    edge = DvlSample(**base, cell_velocities=((32.767, -32.767, 32.767, -32.767),) * 2)  # type: ignore[arg-type]
    assert rdi_pd0.encode_pd0(huge, o) == rdi_pd0.encode_pd0(edge, o)
    e = rdi_pd0.decode(rdi_pd0.encode_pd0(huge, o))
    assert e is not None
