"""The RDI modules follow the codec contract: the registry loads all four protocols by name."""

from __future__ import annotations

from hil_bridge.codecs.registry import CodecRegistry
from sim_core.samples import DvlSample

MODULES = ("hil_bridge.codecs.rdi_pd0", "hil_bridge.codecs.rdi_pd45", "hil_bridge.codecs.rdi_ascii")


def test_registry_loads_every_rdi_protocol() -> None:
    reg = CodecRegistry(modules=MODULES)
    assert reg.broken == {}
    assert reg.names() == ["rdi_pd0", "rdi_pd4", "rdi_pd5", "rdi_pd6"]
    sample = DvlSample(t_ns=0, utc_ns=0, ensemble=1, bottom_valid=False)
    for codec in reg:
        opts = codec.default_options()
        for message, encode in codec.encoders.items():
            assert codec.sample_types[message] is DvlSample
            raw = encode(sample, opts)
            parser = codec.make_parser(opts)
            got = parser.feed(raw)
            assert got and parser.stats.error_count == 0, (codec.name, message)
    assert reg.get("rdi_pd6").messages[0] == "PD6"
