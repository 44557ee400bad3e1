"""Real PD0 captures (OOI glider and AUV files) decode to the values of their ``.yml`` references.

Every key of every particle in the ``.yml`` is either compared with what our decoder makes of the same
bytes, or listed in ``SKIPPED`` with the reason; a key that is neither fails the test, so a reference
field can never be ignored silently. Integer references are compared exactly (they are the wire integers
OOI's parser read); our physical values are scaled back with the table's own scale.
"""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from hil_bridge.codecs import rdi_pd0
from hil_bridge.codecs.rdi_pd0 import Pd0Ensemble
from hil_bridge.errors import DecodeError

META = {"_index", "particle_object", "particle_type", "internal_timestamp"}
SKIPPED = {
    # OOI reads 4 bytes past the end of the 46-byte ExplorerDVL variable leader (into the next block):
    # no correct decoder reproduces it. test_auv_pressure_is_not_reproduced asserts we do not.
    "pressure@adcp_auv_3",
}
FILES = [
    ("ND072022.PD0", "ND072022_recov.yml", "pathfinder"),
    ("NE051351.PD0", "NE051351.yml", "pathfinder"),
    ("ND161646.PD0", "ND161646.yml", "pathfinder"),
    ("adcp_auv_3.pd0", "adcp_auv_3.yml", "workhorse"),
]
# OOI names of the EZ / sensors-available bits -> our sensor names
EZ_NAMES = {"speed": "sound_speed", "depth": "depth", "heading": "heading", "pitch": "pitch", "roll": "roll",
            "conductivity": "salinity", "temperature": "temperature", "temperature_eu": "temperature_eu"}
NTP_EPOCH = dt.datetime(1900, 1, 1)


def _i(x: float, scale: float) -> int:
    return round(x / scale)


def _mm(values: Any) -> list[int]:
    return [-32768 if math.isnan(v) else round(v * 1000) for v in values]


def ooi_view(e: Pd0Ensemble, ez_layout: str) -> dict[str, Any]:
    """Our decoded ensemble expressed in OOI's particle keys and integer units."""
    f, v, bt = e.fixed, e.variable, e.bottom_track
    assert f is not None and v is not None
    out: dict[str, Any] = {
        "num_cells": f.cells, "cell_length": _i(f.cell_size_m, 0.01), "bin_1_distance": _i(f.bin1_distance_m, 0.01),
        "firmware_version": f.fw_version, "firmware_revision": f.fw_revision, "data_flag": f.sim_flag,
        "lag_length": f.lag_length, "num_beams": f.beams, "pings_per_ensemble": f.pings_per_ensemble,
        "blank_after_transmit": _i(f.blank_m, 0.01), "signal_processing_mode": f.signal_mode,
        "low_corr_threshold": f.low_corr_threshold, "num_code_repetitions": f.code_reps,
        "percent_good_min": f.pg_min, "error_vel_threshold": _i(f.error_velocity_max_m_s, 0.001),
        "time_per_ping_minutes": f.tpp_minutes, "time_per_ping_seconds": f.tpp_seconds,
        "time_per_ping_hundredths": f.tpp_hundredths,
        "heading_alignment": _i(f.heading_alignment_deg, 0.01), "heading_bias": _i(f.heading_bias_deg, 0.01),
        "reference_layer_start": f.ref_layer_start, "reference_layer_stop": f.ref_layer_end,
        "false_target_threshold": f.false_target_threshold, "low_latency_trigger": f.spare1,
        "transmit_lag_distance": _i(f.xmit_lag_m, 0.01), "system_bandwidth": f.bandwidth,
        "serial_number": str(f.serial_number), "beam_angle": f.beam_angle_deg,
        "sysconfig_frequency": f.frequency_khz, "sysconfig_beam_pattern": int(f.convex),
        "sysconfig_sensor_config": f.system_config >> 4 & 0x3,
        "sysconfig_head_attached": f.system_config >> 6 & 0x1, "sysconfig_vertical_orientation": int(f.up_facing),
        "sysconfig_beam_angle": f.system_config >> 8 & 0x3, "sysconfig_beam_config": f.system_config >> 12 & 0xF,
        "coord_transform_type": rdi_pd0.FRAMES.index(f.coord_frame),
        "coord_transform_tilts": f.coord_transform >> 2 & 1, "coord_transform_beams": f.coord_transform >> 1 & 1,
        "coord_transform_mapping": f.coord_transform & 1,
        "transmit_pulse_length": _i(f.xmit_pulse_length_m, 0.01),
        # variable leader
        "ensemble_number": v.ensemble, "heading": _i(v.heading_deg, 0.01), "pitch": _i(v.pitch_deg, 0.01),
        "roll": _i(v.roll_deg, 0.01), "salinity": v.salinity_ppt, "temperature": _i(v.temperature_c, 0.01),
        "transducer_depth": _i(v.depth_m, 0.1), "speed_of_sound": v.sound_speed_m_s,
        "mpt_minutes": v.mpt_minutes, "mpt_seconds": v.mpt_seconds, "mpt_hundredths": v.mpt_hundredths,
        "heading_stdev": v.heading_std_deg, "pitch_stdev": _i(v.pitch_std_deg, 0.1),
        "roll_stdev": _i(v.roll_std_deg, 0.1), "bit_result": v.bit_result, "error_status_word": v.error_status,
        "adc_transmit_current": v.adc[0], "adc_transmit_voltage": v.adc[1], "adc_ambient_temp": v.adc[2],
        "adc_pressure_plus": v.adc[3], "adc_pressure_minus": v.adc[4], "adc_attitude_temp": v.adc[5],
        "adc_attitude": v.adc[6], "adc_contamination_sensor": v.adc[7],
    }
    if v.pressure_dbar is not None:
        out["pressure"] = _i(v.pressure_dbar, 0.001)  # daPa
        assert v.pressure_variance_dbar is not None
        out["pressure_variance"] = _i(v.pressure_variance_dbar, 0.001)
    for kind, available in (("source", False), ("available", True)):
        names = set(f.sensors(ez_layout, available))
        for ooi, ours in EZ_NAMES.items():
            out[f"sensor_{kind}_{ooi}"] = int(ours in names)
    if e.velocity_m_s is not None:
        cols = list(zip(*e.velocity_m_s, strict=True))
        for k, names in enumerate((("water_velocity_east", "water_velocity_forward"),
                                   ("water_velocity_north", "water_velocity_starboard"),
                                   ("water_velocity_up", "water_velocity_vertical"), ("error_velocity",))):
            for name in names:
                out[name] = _mm(cols[k])
    for block, prefix in ((e.correlation, "correlation_magnitude_beam"), (e.echo_intensity, "echo_intensity_beam")):
        assert block is not None
        for b in range(4):
            out[f"{prefix}{b + 1}"] = [c[b] for c in block]
    assert e.percent_good is not None
    for b, name in enumerate(("percent_good_3beam", "percent_transforms_reject", "percent_bad_beams",
                              "percent_good_4beam")):
        out[name] = [c[b] for c in e.percent_good]
    if bt is not None:
        out.update({
            "bt_pings_per_ensemble": bt.pings, "bt_delay_before_reacquire": bt.reacquire_delay,
            "bt_corr_magnitude_min": bt.corr_min, "bt_eval_magnitude_min": bt.amp_min,
            "bt_percent_good_min": bt.pg_min, "bt_mode": bt.mode,
            "bt_error_velocity_max": _i(bt.error_velocity_max_m_s, 0.001), "bt_max_depth": _i(bt.max_depth_m, 0.1),
            "bt_ref_layer_min": _i(bt.ref_layer_min_m, 0.1), "bt_ref_layer_near": _i(bt.ref_layer_near_m, 0.1),
            "bt_ref_layer_far": _i(bt.ref_layer_far_m, 0.1), "bt_gain": bt.gain,
        })
        for b in range(4):
            n = b + 1
            out[f"bt_beam{n}_range"] = bt.range_cm[b]
            out[f"bt_beam{n}_correlation"] = bt.correlation[b]
            out[f"bt_beam{n}_eval_amp"] = bt.eval_amp[b]
            out[f"bt_beam{n}_percent_good"] = bt.percent_good[b]
            out[f"bt_beam{n}_ref_correlation"] = bt.ref_correlation[b]
            out[f"bt_beam{n}_ref_intensity"] = bt.ref_echo[b]
            out[f"bt_beam{n}_ref_percent_good"] = bt.ref_percent_good[b]
            out[f"bt_beam{n}_rssi_amplitude"] = bt.rssi[b]
        vel, ref = _mm(bt.velocity_m_s), _mm(bt.ref_velocity_m_s)
        for k, names in enumerate((("eastward", "forward"), ("northward", "starboard"), ("upward", "vertical"),
                                   ("error",))):
            for name in names:
                out[f"bt_{name}_velocity"] = vel[k]
                out[f"bt_{name}_ref_layer_velocity"] = ref[k]
    return out


def _ensembles_with_particles(pd0: Path, yml: Path) -> list[tuple[Pd0Ensemble, list[dict[str, Any]]]]:
    parser = rdi_pd0.make_parser()
    ensembles = parser.feed(pd0.read_bytes())
    assert parser.stats.error_count == 0 and parser.stats.bytes_dropped == 0
    groups: list[list[dict[str, Any]]] = []
    for particle in yaml.safe_load(yml.read_text())["data"]:
        if particle["particle_object"].startswith("Velocity"):
            groups.append([])  # OOI emits the velocity particle first for every ensemble
        groups[-1].append(particle)
    assert len(groups) == len(ensembles), "one velocity particle per ensemble"
    return list(zip(ensembles, groups, strict=True))


@pytest.mark.parametrize(("pd0", "yml", "ez_layout"), FILES)
def test_real_file_matches_reference(real_data: Path, pd0: str, yml: str, ez_layout: str) -> None:
    stem = pd0.split(".", maxsplit=1)[0]
    compared: set[str] = set()
    for ens, particles in _ensembles_with_particles(real_data / "pd0" / pd0, real_data / "pd0" / yml):
        ours = ooi_view(ens, ez_layout)
        v = ens.variable
        assert v is not None
        t = dt.datetime(2000 + v.rtc_year, v.rtc_month, v.rtc_day, v.rtc_hour, v.rtc_minute, v.rtc_second)
        ntp = (t - NTP_EPOCH).total_seconds() + v.rtc_hundredths / 100
        for particle in particles:
            # OOI's float timestamp: within 1 ms of the RTC (its own float rounding is ~1e-6 s)
            assert abs(particle["internal_timestamp"] - ntp) < 1e-3
            for key, want in particle.items():
                if key in META or f"{key}@{stem}" in SKIPPED:
                    continue
                assert key in ours, f"{pd0}: reference key {key!r} is neither compared nor skipped"
                assert ours[key] == want, f"{pd0} ensemble {ens.ensemble}: {key}"
                compared.add(key)
    # a sanity floor: every file has the velocity, attitude and per-beam blocks compared
    assert {"heading", "pitch", "roll", "ensemble_number", "echo_intensity_beam4"} <= compared


def test_auv_pressure_is_not_reproduced(real_data: Path) -> None:
    """adcp_auv_3's 46-byte variable leader has no pressure: we decode none (OOI's value is an artifact)."""
    pairs = _ensembles_with_particles(real_data / "pd0" / "adcp_auv_3.pd0", real_data / "pd0" / "adcp_auv_3.yml")
    for ens, particles in pairs:
        assert ens.variable is not None and ens.variable.pressure_dbar is None
        ooi = [p["pressure"] for p in particles if "pressure" in p]
        assert ooi and ooi[0] > 2**31  # the artifact: bytes of the next block read as a u32


def test_auv_unknown_block_and_layout(real_data: Path) -> None:
    """fw 19.13: unknown 0x2000 block kept by offset, 46-byte leader, no reserved bytes, 59-byte fixed leader."""
    ensembles = rdi_pd0.make_parser().feed((real_data / "pd0" / "adcp_auv_3.pd0").read_bytes())
    assert len(ensembles) == 3
    for e in ensembles:
        assert [u[0] for u in e.unknown] == [0x2000]
        assert len(e.unknown[0][1]) == 54 - 2  # its span minus the ID
        assert e.reserved == b""
        assert e.fixed is not None and e.fixed.beam_angle_deg == 30
        assert e.bottom_track is not None and e.bottom_track.reserved_tail is None
    assert [e.ensemble for e in ensembles] == [14, 15, 16]


def test_glider_layout(real_data: Path) -> None:
    """fw 34.x: 58-byte fixed leader (no beam angle), 60-byte variable leader, 81-byte bottom track."""
    (e,) = rdi_pd0.make_parser().feed((real_data / "pd0" / "ND072022.PD0").read_bytes())
    assert e.fixed is not None and e.fixed.beam_angle_deg is None and e.fixed.system_beam_angle_deg == 30
    assert e.variable is not None and e.variable.y2k_month is not None and e.variable.y2k_day is None
    assert e.reserved == b"" and e.padding == (b"",) * len(e.block_ids)


@pytest.mark.parametrize("name", ["ND072022.PD0", "NE051351.PD0", "ND161646.PD0", "adcp_auv_3.pd0",
                                  "LB180210_3_corrupted.PD0"])
def test_reencode_real_ensembles_byte_exact(real_data: Path, name: str) -> None:
    """Our tables cover every block of these files: re-encoding a decoded ensemble gives its exact bytes."""
    ensembles = rdi_pd0.make_parser().feed((real_data / "pd0" / name).read_bytes())
    assert ensembles
    for e in ensembles:
        assert rdi_pd0.encode_ensemble(e) == e.raw


def test_corrupted_ensemble_is_rejected_and_neighbours_parse(real_data: Path) -> None:
    data = (real_data / "pd0" / "LB180210_3_corrupted.PD0").read_bytes()
    # the file is three 446-byte ensembles; the middle one fails its checksum
    parser = rdi_pd0.make_parser()
    out = parser.feed(data)
    assert len(out) == 2
    assert out[0].raw == data[:446] and out[1].raw == data[892:]
    assert dict(parser.stats.errors) == {"checksum mismatch": 1}
    # after the rejected header, the rest of the bad ensemble is skipped as garbage, byte for byte
    assert parser.stats.bytes_dropped == 446 - 1
    with pytest.raises(DecodeError, match="checksum"):
        rdi_pd0.decode(data[446:892])
    # the same in small chunks: the verdict does not depend on how the bytes arrive
    chunked = rdi_pd0.make_parser()
    got = [m for i in range(0, len(data), 7) for m in chunked.feed(data[i : i + 7])]
    assert [m.raw for m in got] == [m.raw for m in out] and chunked.stats.errors == parser.stats.errors
