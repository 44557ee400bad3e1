"""``tools/fuzz_parsers.py``: runs every registered parser, prints counts, and fails on any escape."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

from hil_bridge.codecs.nmea_framing import SentenceParser, frame, split_sentence
from hil_bridge.codecs.registry import Codec, default_registry
from sim_core.samples import HeadingSample

REPO = Path(__file__).resolve().parents[3]
TOOL = REPO / "tools" / "fuzz_parsers.py"


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("fuzz_parsers_tool", TOOL)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_tool_fuzzes_every_registered_protocol_and_exits_0() -> None:
    proc = subprocess.run([sys.executable, str(TOOL), "--n", "1500", "--seed", "3"], cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = {line.split()[0]: line.split()[1:] for line in proc.stdout.splitlines()[1:] if not line.startswith(" ")}
    assert set(rows) == set(default_registry().names())
    for name, cols in rows.items():
        corpus, msgs, errors, decoded, rejected = (int(c) for c in cols[:5])
        assert corpus > 0, f"{name}: empty corpus"
        # every input went through the decoder (accepted or rejected) and the mutations did break things
        assert decoded + rejected == 1500 and rejected > 0, name
        assert msgs + errors > 0, name


def _codec_with_decode(decode: Any) -> Codec:
    def enc(sample: Any, options: Any) -> bytes:
        return frame(f"HCHDT,{sample.heading_true_deg:.1f},T")

    ns = SimpleNamespace(
        Options=dict, options_from_dict=lambda d, s: dict(d), ENCODERS={"HDT": enc},
        SAMPLE_TYPES={"HDT": HeadingSample}, make_parser=lambda options=None: SentenceParser(), decode=decode,
    )
    return Codec.from_namespace("fake", "test", ns)


def test_an_escaping_exception_is_reported() -> None:
    tool = _tool()

    def fragile(data: bytes, options: Any = None) -> Any:
        s = split_sentence(data)  # DecodeError for broken framing: allowed
        return float(s.fields[0])  # ValueError on a mangled number: a bug the tool must catch

    res = tool.fuzz_codec(_codec_with_decode(fragile), 3000, 1)
    assert res.failures and "decode raised ValueError" in res.failures[0]

    def sound(data: bytes, options: Any = None) -> Any:
        return split_sentence(data)

    assert tool.fuzz_codec(_codec_with_decode(sound), 3000, 1).failures == []
