"""The codec benchmark runs and reports every registered codec's messages (figures are not judged here)."""

from __future__ import annotations

import math

from hil_bridge.benchmarks import codecs as bench
from hil_bridge.codecs.registry import default_registry


def test_codec_benchmark_reports_every_message_once() -> None:
    figures = bench.run(quick=True)
    expected = {f"{c.name}.{m}" for c in default_registry() for m in c.encoders}
    assert set(figures["codec_us"]) == expected
    for name, f in figures["codec_us"].items():
        assert set(f) == {"encode", "parse"}, name
        assert all(math.isfinite(v) and v > 0 for v in f.values()), name
    assert figures["pd0_encode_us_bt_20cells"] > 0
    us = figures["nmea_gga_rmc_us"]
    assert figures["nmea_encode_speedup_vs_pynmeagps"] == round(us["pynmeagps"] / us["ours"], 2)
