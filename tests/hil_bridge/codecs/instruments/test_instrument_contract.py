"""Every instrument codec of issue 4 through the registry: the codec contract holds for each protocol."""

from __future__ import annotations

import pytest

from hil_bridge.codecs.registry import CodecRegistry
from hil_bridge.errors import ConfigError
from sim_core.samples import AltimeterSample, CtdSample, DvlSample, GpsSample, HeadingSample, PressureSample, UsblSample

MODULES = (
    "hil_bridge.codecs.altimeters",
    "hil_bridge.codecs.pressure",
    "hil_bridge.codecs.usbl",
    "hil_bridge.codecs.dvl_waterlinked",
    "hil_bridge.codecs.dvl_nortek",
    "hil_bridge.codecs.nmea2000",
)
PROTOCOLS = {
    "tritech_pa500": ["RANGE", "PADBT"],
    "valeport_va500": ["PRVAT"],
    "benthos_psa916": ["RANGE"],
    "paroscientific_digiquartz": ["P3", "P4"],
    "keller_s30": ["F73", "F48"],
    "valeport_miniips": ["PIPS", "STANDARD", "CSV"],
    "seabird_sbe37": ["CTD"],
    "kongsberg_psimssb": ["PSIMSSB"],
    "ixblue_ptsag": ["PTSAG", "PTSAX"],
    "sonardyne_psonlld": ["PSONLLD"],
    "evologics_usbllong": ["USBLLONG", "USBLANGLES"],
    "waterlinked_a50": ["wrz", "wru", "wrp", "wrx"],
    "waterlinked_a50_json": ["velocity", "position_local"],
    "nortek_pnorbt": ["PNORBT7", "PNORBT9", "PNORWT7", "PNORWT9"],
    "nmea2000": ["129025", "129026", "127250", "128267", "130311", "129029"],
}
POLLED = {"tritech_pa500", "paroscientific_digiquartz", "keller_s30"}

SAMPLES: dict[type, object] = {
    AltimeterSample: AltimeterSample(t_ns=1, range_m=12.5, pressure_dbar=3.0),
    PressureSample: PressureSample(t_ns=1, pressure_dbar=120.0, depth_m=119.0, temperature_c=8.5),
    CtdSample: CtdSample(t_ns=1, conductivity_s_m=4.1, temperature_c=8.5, pressure_dbar=120.0),
    GpsSample: GpsSample(t_ns=1, utc_ns=1_765_627_384_567_000_000, lat_deg=47.5, lon_deg=-122.25),
    HeadingSample: HeadingSample(t_ns=1, heading_true_deg=123.4, heading_mag_deg=110.0),
    DvlSample: DvlSample(
        t_ns=1, utc_ns=1_765_627_384_567_000_000, ensemble=7, bottom_valid=True,
        beam_ranges_m=(20.0, 21.0, 22.0, 23.0), bt_vel_beam=(0.1, 0.2, 0.3, 0.4),
        bt_vel_instrument=(1.0, 0.1, 0.01, 0.0), bt_vel_ship=(0.1, 1.0, -0.01, 0.0), altitude_m=19.0,
        fom_m_s=0.003, water_valid=True, wt_vel_instrument=(0.9, 0.2, 0.0, 0.0),
    ),
    UsblSample: UsblSample(
        t_ns=1, utc_ns=1_765_627_384_567_000_000, target_id=2, valid=True, slant_range_m=50.0, bearing_deg=10.0,
        elevation_deg=45.0, relative_ned_m=(34.8, 6.1, 35.4), relative_xyz_m=(30.0, 19.0, 35.4),
        lat_deg=47.5, lon_deg=-122.25, depth_m=35.4, accuracy_m=0.5,
    ),
}


@pytest.fixture(scope="module")
def registry() -> CodecRegistry:
    return CodecRegistry(modules=MODULES)


def test_every_protocol_is_registered(registry: CodecRegistry) -> None:
    assert registry.broken == {}
    assert registry.names() == sorted(PROTOCOLS)
    for name, messages in PROTOCOLS.items():
        codec = registry.get(name)
        assert list(codec.messages) == messages
        assert set(codec.sample_types) == set(messages)
        assert codec.can_answer_polls == (name in POLLED)


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
def test_options_checked(name: str, registry: CodecRegistry) -> None:
    codec = registry.get(name)
    assert codec.default_options() == codec.options_cls()
    with pytest.raises(ConfigError, match=r"^profiles/x\.toml: options\.no_such_option: expected one of"):
        codec.options_from_dict({"no_such_option": 1}, "profiles/x.toml")


@pytest.mark.parametrize(("name", "message"), [(n, m) for n, ms in PROTOCOLS.items() for m in ms])
def test_encode_then_parse(name: str, message: str, registry: CodecRegistry) -> None:
    codec = registry.get(name)
    opt = codec.default_options()
    sample = SAMPLES[codec.sample_types[message]]
    wire = codec.encoder(message)(sample, opt)
    parser = codec.make_parser(opt)
    got = parser.feed(wire)
    # wru is one line per transducer; every other message is one message
    assert len(got) == (4 if message == "wru" else 1)
    assert parser.stats.error_count == 0 and parser.stats.bytes_dropped == 0
    if message != "wru":
        codec.decode(wire, opt)  # the strict decoder accepts it too
