"""Golden bytes for every NMEA sentence, written out by hand, checked by the encoder AND the parser.

The first ten are the checksum vectors of ``shared/specs/protocols.md`` section 1; the others are lines
real receivers wrote (the gpsd and pynmeagps captures in ``shared/data/real/nmea``) or hand-built
no-fix forms. Each is produced by the encoder from a sample holding those values with the options of
that receiver, and decoded back to those values. Checksums are also recomputed by an independent XOR.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass
from typing import Any

import pytest
from nmea_helpers import assert_fields, utc_ns, xor_checksum

from hil_bridge.codecs import nmea0183 as nm
from hil_bridge.codecs.nmea_framing import HEX_UPPER
from hil_bridge.errors import ConfigError, DecodeError
from sim_core.samples import AltimeterSample, GpsSample, HeadingSample

KN = nm.KNOT_M_S
NAN = math.nan


@dataclass(frozen=True)
class Golden:
    name: str  # ENCODERS key
    wire: bytes
    sample: Any
    options: nm.Options
    expected: dict[str, Any]  # decoded message attributes


def gps(**kw: Any) -> GpsSample:
    return GpsSample(t_ns=0, **kw)


GOLDEN: list[Golden] = [
    # ---------------------------------------------------------------- the spec's checksum vectors
    Golden(
        "GGA",
        b"$GNGGA,"
        b"001043.00,"  # UTC 00:10:43.00 (2 decimals)
        b"4404.14036,N,"  # lat 44 deg 04.14036 min N (5 decimals)
        b"12118.85961,W,"  # lon 121 deg 18.85961 min W
        b"1,"  # quality 1 GPS
        b"12,"  # satellites used
        b"0.98,"  # HDOP (2 decimals)
        b"1113.0,M,"  # altitude MSL, metres
        b"-21.3,M"  # geoid separation, metres; no DGPS fields (12-field form)
        b"*47\r\n",
        gps(
            utc_ns=utc_ns(2017, 1, 10, 0, 10, 43),
            lat_deg=44 + 4.14036 / 60,
            lon_deg=-(121 + 18.85961 / 60),
            alt_msl_m=1113.0,
            geoid_sep_m=-21.3,
            num_sats=12,
            hdop=0.98,
        ),
        nm.Options(talker="GN", latlon_decimals=5, dop_decimals=2, gga_dgps_fields=False),
        dict(
            talker="GN",
            utc_s=643.0,
            lat_deg=44 + 4.14036 / 60,
            lon_deg=-(121 + 18.85961 / 60),
            fix_quality=1,
            num_sats=12,
            hdop=0.98,
            alt_msl_m=1113.0,
            geoid_sep_m=-21.3,
            dgps_age_s=NAN,
            dgps_station=None,
        ),
    ),
    Golden(
        "RMC",
        b"$GNRMC,"
        b"001031.00,"  # UTC 00:10:31.00
        b"A,"  # status valid
        b"4404.13993,N,"  # lat
        b"12118.86023,W,"  # lon
        b"0.146,"  # SOG knots (3 decimals)
        b","  # COG empty (not moving enough)
        b"100117,"  # date 10 Jan 2017
        b",,"  # magnetic variation and its E/W empty
        b"A"  # mode A autonomous (2.3)
        b"*7B\r\n",
        gps(
            utc_ns=utc_ns(2017, 1, 10, 0, 10, 31),
            lat_deg=44 + 4.13993 / 60,
            lon_deg=-(121 + 18.86023 / 60),
            sog_m_s=0.146 * KN,
        ),
        nm.Options(talker="GN", latlon_decimals=5, speed_decimals=3, version="2.3"),
        dict(
            utc_s=631.0,
            status="A",
            sog_m_s=0.146 * KN,
            cog_deg=NAN,
            date=dt.date(2017, 1, 10),
            mag_var_deg=NAN,
            mode="A",
            nav_status="",
        ),
    ),
    Golden(
        "VTG",
        b"$GPVTG,"
        b"220.86,T,"  # COG true
        b",M,"  # COG magnetic empty (variation unknown)
        b"2.550,N,"  # SOG knots
        b"4.724,K,"  # SOG km/h: the receiver rounds each from a finer speed (2.55049 kn)
        b"A"  # mode
        b"*34\r\n",
        gps(utc_ns=0, lat_deg=0.0, lon_deg=0.0, cog_deg=220.86, sog_m_s=2.55049 * KN),
        nm.Options(speed_decimals=3, course_decimals=2),
        dict(cog_deg=220.86, cog_mag_deg=NAN, sog_m_s=2.550 * KN, sog_kmh_m_s=4.724 * nm.KMH_M_S, mode="A"),
    ),
    Golden(
        "ZDA",
        b"$GPZDA,"
        b"160012.71,"  # UTC 16:00:12.71
        b"11,03,2004,"  # day, month, four-digit year
        b"-1,00"  # local zone hours, minutes
        b"*7D\r\n",
        gps(utc_ns=utc_ns(2004, 3, 11, 16, 0, 12, 710_000_000), lat_deg=0.0, lon_deg=0.0),
        nm.Options(zda_zone_hours=-1, zda_zone_minutes=0),
        dict(utc_s=57612.71, day=11, month=3, year=2004, zone_hours=-1, zone_minutes=0),
    ),
    Golden(
        "GST",
        b"$GPGST,"
        b"182141.000,"  # UTC, 3 decimals
        b"15.5,"  # RMS of the pseudorange residuals, m
        b"15.3,"  # sigma semi-major, m
        b"7.2,"  # sigma semi-minor, m
        b"21.8,"  # orientation of the semi-major axis, deg true
        b"0.9,"  # sigma lat, m
        b"0.5,"  # sigma lon, m
        b"0.8"  # sigma alt, m
        b"*54\r\n",
        gps(
            utc_ns=utc_ns(2020, 1, 1, 18, 21, 41),
            lat_deg=0.0,
            lon_deg=0.0,
            rms_m=15.5,
            sigma_major_m=15.3,
            sigma_minor_m=7.2,
            sigma_orientation_deg=21.8,
            sigma_lat_m=0.9,
            sigma_lon_m=0.5,
            sigma_alt_m=0.8,
        ),
        nm.Options(time_decimals=3),
        dict(
            utc_s=66101.0,
            rms_m=15.5,
            sigma_major_m=15.3,
            sigma_minor_m=7.2,
            sigma_orientation_deg=21.8,
            sigma_lat_m=0.9,
            sigma_lon_m=0.5,
            sigma_alt_m=0.8,
        ),
    ),
    Golden(
        "GSA",
        b"$GNGSA,"
        b"A,"  # selection automatic
        b"3,"  # 3-D fix
        b"80,71,73,79,69,,,,,,,,"  # 12 satellite slots, 5 used
        b"1.83,1.09,1.47"  # PDOP, HDOP, VDOP (no system ID before 4.11)
        b"*17\r\n",
        gps(utc_ns=0, lat_deg=0.0, lon_deg=0.0, sat_ids=(80, 71, 73, 79, 69), pdop=1.83, hdop=1.09, vdop=1.47),
        nm.Options(talker="GN", dop_decimals=2, version="4.1"),
        dict(selection="A", fix_type=3, sat_ids=(80, 71, 73, 79, 69), pdop=1.83, hdop=1.09, vdop=1.47, system_id=None),
    ),
    Golden(
        "HDT",
        b"$GPHDT,"
        b"274.07,T"  # true heading, 2 decimals
        b"*03\r\n",
        HeadingSample(t_ns=0, heading_true_deg=274.07, heading_mag_deg=NAN),
        nm.Options(heading_decimals=2),
        dict(heading_true_deg=274.07),
    ),
    Golden(
        "DBT",
        b"$SDDBT,"
        b"7.8,f,"  # depth below transducer, feet
        b"2.4,M,"  # metres
        b"1.3,F"  # fathoms
        b"*0D\r\n",
        AltimeterSample(t_ns=0, range_m=2.377),
        nm.Options(talker="SD"),
        dict(talker="SD", range_from_ft_m=7.8 * nm.FOOT_M, range_m=2.4, range_from_fathoms_m=1.3 * nm.FATHOM_M),
    ),
    Golden(
        "DPT",
        b"$INDPT,"
        b"2.3,"  # depth below transducer, m
        b"0.0"  # offset, m (no max range field before 3.0)
        b"*46\r\n",
        AltimeterSample(t_ns=0, range_m=2.3),
        nm.Options(talker="IN", version="2.3"),
        dict(talker="IN", range_m=2.3, offset_m=0.0, max_range_m=NAN),
    ),
    Golden(
        "GGA",
        b"$GPGGA,"
        b"123519,"  # UTC 12:35:19, no decimals
        b"4807.038,N,"  # lat 48 deg 07.038 min N (3 decimals)
        b"01131.000,E,"  # lon 11 deg 31.000 min E, leading zero kept
        b"1,"  # GPS fix
        b"08,"  # satellites, zero-padded
        b"0.9,"  # HDOP
        b"545.4,M,"  # altitude
        b"46.9,M,"  # geoid separation
        b","  # DGPS age empty
        b""  # DGPS station empty
        b"*47\r\n",
        gps(
            utc_ns=utc_ns(1994, 3, 23, 12, 35, 19),
            lat_deg=48 + 7.038 / 60,
            lon_deg=11 + 31 / 60,
            alt_msl_m=545.4,
            geoid_sep_m=46.9,
            num_sats=8,
            hdop=0.9,
        ),
        nm.Options(time_decimals=0, latlon_decimals=3),
        dict(utc_s=45319.0, lat_deg=48 + 7.038 / 60, lon_deg=11 + 31 / 60, num_sats=8, hdop=0.9, alt_msl_m=545.4),
    ),
    # ---------------------------------------------------------------- lines real receivers wrote
    Golden(
        "RMC",  # Garmin 15x (garmin15x.log): NMEA 2.1, zero-padded 5-wide speed/course/variation
        b"$GPRMC,"
        b"113258,"  # UTC
        b"A,"  # valid
        b"3238.9148,N,"  # lat
        b"10822.4466,W,"  # lon
        b"005.3,"  # SOG knots, %05.1f
        b"247.1,"  # COG
        b"181022,"  # 18 Oct 2022
        b"009.3,E"  # variation 9.3 deg east; no mode field (2.1)
        b"*6B\r\n",
        gps(
            utc_ns=utc_ns(2022, 10, 18, 11, 32, 58),
            lat_deg=32 + 38.9148 / 60,
            lon_deg=-(108 + 22.4466 / 60),
            fix_quality=2,
            sog_m_s=5.3 * KN,
            cog_deg=247.1,
            mag_var_deg=9.3,
        ),
        nm.Options(version="2.1", time_decimals=0, speed_decimals=1, course_decimals=1, speed_course_width=5),
        dict(status="A", sog_m_s=5.3 * KN, cog_deg=247.1, date=dt.date(2022, 10, 18), mag_var_deg=9.3, mode=""),
    ),
    Golden(
        "GGA",  # Garmin 15x: DGPS fix
        b"$GPGGA,113258,"  # UTC
        b"3238.9148,N,10822.4466,W,"  # position
        b"2,"  # DGPS
        b"08,1.1,"  # sats, HDOP
        b"1577.4,M,-24.6,M,"  # altitude, geoid separation
        b","  # DGPS age empty
        b"*4D\r\n",
        gps(
            utc_ns=utc_ns(2022, 10, 18, 11, 32, 58),
            lat_deg=32 + 38.9148 / 60,
            lon_deg=-(108 + 22.4466 / 60),
            fix_quality=2,
            hdop=1.1,
            alt_msl_m=1577.4,
            geoid_sep_m=-24.6,
        ),
        nm.Options(time_decimals=0),
        dict(fix_quality=2, num_sats=8, alt_msl_m=1577.4, geoid_sep_m=-24.6),
    ),
    Golden(
        "GGA",  # BU-353 (SiRF III, bu353-glonass.log): satellites not zero-padded, 3-decimal seconds
        b"$GPGGA,081412.000,"  # UTC
        b"5541.1956,N,03737.2877,E,"  # position
        b"1,"  # GPS
        b"5,"  # satellites: "5", not "05"
        b"4.87,"  # HDOP 2 decimals
        b"66.2,M,14.5,M,,"  # altitude, separation, empty DGPS
        b"*6A\r\n",
        gps(
            utc_ns=utc_ns(2014, 5, 26, 8, 14, 12),
            lat_deg=55 + 41.1956 / 60,
            lon_deg=37 + 37.2877 / 60,
            num_sats=5,
            hdop=4.87,
            alt_msl_m=66.2,
            geoid_sep_m=14.5,
        ),
        nm.Options(time_decimals=3, sats_zero_pad=False, dop_decimals=2),
        dict(num_sats=5, hdop=4.87, lon_deg=37 + 37.2877 / 60),
    ),
    Golden(
        "ZDA",  # BU-353: local zone fields empty
        b"$GPZDA,081411.000,"  # UTC
        b"26,05,2014,"  # date
        b","  # zone hours empty
        b""  # zone minutes empty
        b"*5D\r\n",
        gps(utc_ns=utc_ns(2014, 5, 26, 8, 14, 11), lat_deg=0.0, lon_deg=0.0),
        nm.Options(time_decimals=3, zda_zone=False),
        dict(day=26, month=5, year=2014, zone_hours=None, zone_minutes=None),
    ),
    Golden(
        "RMC",  # BU-353 GLONASS: GN talker
        b"$GNRMC,081411.000,A,"  # UTC, valid
        b"5541.1955,N,03737.2872,E,"  # position
        b"0.60,301.29,"  # SOG knots, COG
        b"260514,"  # 26 May 2014
        b",,"  # variation empty
        b"A"  # mode
        b"*74\r\n",
        gps(
            utc_ns=utc_ns(2014, 5, 26, 8, 14, 11),
            lat_deg=55 + 41.1955 / 60,
            lon_deg=37 + 37.2872 / 60,
            sog_m_s=0.60 * KN,
            cog_deg=301.29,
        ),
        nm.Options(talker="GN", time_decimals=3),
        dict(talker="GN", sog_m_s=0.60 * KN, cog_deg=301.29),
    ),
    Golden(
        "GLL",  # u-blox 7 (pygpsdata-BADHDR.log)
        b"$GPGLL,"
        b"5327.04024,N,"  # lat
        b"00214.41560,W,"  # lon, two leading zeros
        b"102929.00,"  # UTC
        b"A,"  # status valid
        b"A"  # mode autonomous
        b"*7A\r\n",
        gps(utc_ns=utc_ns(2021, 3, 7, 10, 29, 29), lat_deg=53 + 27.04024 / 60, lon_deg=-(2 + 14.41560 / 60)),
        nm.Options(latlon_decimals=5),
        dict(lat_deg=53 + 27.04024 / 60, lon_deg=-(2 + 14.41560 / 60), utc_s=37769.0, status="A", mode="A"),
    ),
    Golden(
        "VTG",  # u-blox 7: no course while nearly stationary
        b"$GPVTG,"
        b",T,"  # COG true empty
        b",M,"  # COG magnetic empty
        b"0.273,N,"  # knots
        b"0.506,K,"  # km/h
        b"A"  # mode
        b"*26\r\n",
        gps(utc_ns=0, lat_deg=0.0, lon_deg=0.0, sog_m_s=0.273 * KN),
        nm.Options(speed_decimals=3),
        dict(cog_deg=NAN, sog_m_s=0.273 * KN, sog_kmh_m_s=0.506 * nm.KMH_M_S),
    ),
    Golden(
        "GSA",  # u-blox M8 NMEA 4.11 (pygpsdata-mixed.log): system ID appended
        b"$GNGSA,A,3,"  # selection, 3-D
        b"20,10,23,,,,,,,,,,"  # satellites
        b"12.55,8.68,9.07,"  # DOPs
        b"1"  # system ID 1 = GPS
        b"*38\r\n",
        gps(utc_ns=0, lat_deg=0.0, lon_deg=0.0, sat_ids=(20, 10, 23), pdop=12.55, hdop=8.68, vdop=9.07),
        nm.Options(talker="GN", version="4.11", dop_decimals=2, system_id=1),
        dict(sat_ids=(20, 10, 23), pdop=12.55, system_id=1),
    ),
    Golden(
        "RMC",  # u-blox M8 NMEA 4.1 (pygpsdata-nmeabadck2.log): nav status V appended
        b"$GNRMC,115934.00,A,"  # UTC, valid
        b"5327.03889,N,00214.41531,W,"  # position
        b"0.145,,"  # SOG, COG empty
        b"200122,"  # 20 Jan 2022
        b",,"  # variation empty
        b"A,"  # mode
        b"V"  # navigational status (u-blox: V, not provided)
        b"*02\r\n",
        gps(
            utc_ns=utc_ns(2022, 1, 20, 11, 59, 34),
            lat_deg=53 + 27.03889 / 60,
            lon_deg=-(2 + 14.41531 / 60),
            sog_m_s=0.145 * KN,
        ),
        nm.Options(talker="GN", version="4.1", latlon_decimals=5, speed_decimals=3),
        dict(mode="A", nav_status="V", date=dt.date(2022, 1, 20)),
    ),
    # ---------------------------------------------------------------- heading sentences
    Golden(
        "HDG",  # [GPSD] NMEA Revealed's example
        b"$HCHDG,"
        b"98.3,"  # magnetic sensor heading
        b"0.0,E,"  # deviation
        b"12.6,W"  # variation 12.6 deg west
        b"*57\r\n",
        HeadingSample(t_ns=0, heading_true_deg=85.7, heading_mag_deg=98.3, deviation_deg=0.0, variation_deg=-12.6),
        nm.Options(talker="HC"),
        dict(heading_mag_deg=98.3, deviation_deg=0.0, variation_deg=-12.6),
    ),
    Golden(
        "HDG",  # with deviation: the sensor heading is the magnetic heading less the deviation
        b"$HCHDG,"
        b"98.5,"  # sensor heading: magnetic 100.0 - deviation 1.5
        b"1.5,E,"  # deviation 1.5 deg east
        b"3.2,W"  # variation 3.2 deg west
        b"*61\r\n",
        HeadingSample(t_ns=0, heading_true_deg=96.8, heading_mag_deg=100.0, deviation_deg=1.5, variation_deg=-3.2),
        nm.Options(talker="HC"),
        dict(heading_sensor_deg=98.5, heading_mag_deg=100.0, heading_true_deg=96.8, deviation_deg=1.5),
    ),
    Golden(
        "HDM",
        b"$HCHDM,"
        b"238.5,M"  # magnetic heading
        b"*25\r\n",
        HeadingSample(t_ns=0, heading_true_deg=NAN, heading_mag_deg=238.5),
        nm.Options(talker="HC"),
        dict(heading_mag_deg=238.5),
    ),
    Golden(
        "HDT",  # 359.996 deg rounds to 360.00, which wraps to 0.00
        b"$GPHDT,0.00,T*05\r\n",
        HeadingSample(t_ns=0, heading_true_deg=359.996, heading_mag_deg=NAN),
        nm.Options(heading_decimals=2),
        dict(heading_true_deg=0.0),
    ),
    Golden(
        "DPT",  # NMEA 3.0: maximum range scale appended; transducer 0.5 m above the keel
        b"$SDDPT,"
        b"12.3,"  # depth below transducer
        b"-0.5,"  # offset: negative = transducer to keel
        b"100.0"  # maximum range scale in use
        b"*4C\r\n",
        AltimeterSample(t_ns=0, range_m=12.3),
        nm.Options(talker="SD", version="3.0", dpt_offset_m=-0.5, dpt_max_range_m=100.0),
        dict(range_m=12.3, offset_m=-0.5, max_range_m=100.0),
    ),
    # ---------------------------------------------------------------- no-fix / no-return forms
    Golden(
        "GGA",
        b"$GPGGA,123519.00,"  # UTC still running
        b",,,,"  # no position
        b"0,"  # quality 0: no fix
        b"00,"  # no satellites
        b"99.99,"  # HDOP at its no-fix marker
        b",M,,M,"  # altitude and separation empty, units kept
        b","  # DGPS
        b"*6B\r\n",
        gps(utc_ns=utc_ns(2004, 3, 11, 12, 35, 19), lat_deg=NAN, lon_deg=NAN, fix_quality=0, num_sats=0, hdop=99.99),
        nm.Options(dop_decimals=2),
        dict(lat_deg=NAN, lon_deg=NAN, fix_quality=0, num_sats=0, alt_msl_m=NAN, geoid_sep_m=NAN),
    ),
    Golden(
        "RMC",
        b"$GPRMC,123519.00,"  # UTC
        b"V,"  # status: void
        b",,,,"  # no position
        b",,"  # no speed, no course
        b"110304,"  # date still known
        b",,"  # variation
        b"N"  # mode: not valid
        b"*77\r\n",
        gps(utc_ns=utc_ns(2004, 3, 11, 12, 35, 19), lat_deg=44.0, lon_deg=-121.0, fix_quality=0, cog_deg=10.0),
        nm.Options(),
        dict(status="V", lat_deg=NAN, sog_m_s=NAN, cog_deg=NAN, mode="N", date=dt.date(2004, 3, 11)),
    ),
    Golden(
        "GLL",
        b"$GPGLL,,,,,"  # no position
        b"123519.00,"  # UTC
        b"V,"  # void
        b"N"  # not valid
        b"*47\r\n",
        gps(utc_ns=utc_ns(2004, 3, 11, 12, 35, 19), lat_deg=44.0, lon_deg=-121.0, fix_quality=0),
        nm.Options(),
        dict(lat_deg=NAN, status="V", mode="N"),
    ),
    Golden(
        "VTG",
        b"$GPVTG,,T,,M,,N,,K,N*2C\r\n",  # every value empty, units kept, mode N
        gps(utc_ns=0, lat_deg=NAN, lon_deg=NAN, fix_quality=0),
        nm.Options(),
        dict(cog_deg=NAN, sog_m_s=NAN, mode="N"),
    ),
    Golden(
        "GSA",
        b"$GPGSA,A,"  # automatic
        b"1,"  # fix type 1: none
        b",,,,,,,,,,,,"  # no satellites
        b"99.99,99.99,99.99"  # DOPs at their no-fix marker
        b"*30\r\n",
        gps(utc_ns=0, lat_deg=NAN, lon_deg=NAN, fix_quality=0, sat_ids=(1, 2), pdop=99.99, hdop=99.99, vdop=99.99),
        nm.Options(dop_decimals=2),
        dict(fix_type=1, sat_ids=()),
    ),
    Golden(
        "DBT",
        b"$SDDBT,,f,,M,,F*28\r\n",  # no bottom return: every depth empty
        AltimeterSample(t_ns=0, range_m=NAN, valid=False),
        nm.Options(talker="SD"),
        dict(range_m=NAN, range_from_ft_m=NAN, range_from_fathoms_m=NAN),
    ),
    # ---------------------------------------------------------------- roll-overs
    Golden(
        "RMC",  # 23:59:59.995 rounds to the next day: the date carries, and so does the year
        b"$GPRMC,000000.00,A,"  # UTC rounded up to midnight
        b"0000.0000,N,"  # lat -0.0 prints as 0 deg N, never "S"
        b"18000.0000,W,"  # lon -180: 180 deg W
        b"0.00,0.00,"  # speed; course 359.999 rounds to 360.00 -> 0.00
        b"010100,"  # 1 Jan 2000
        b"0.0,E,"  # variation -0.0: 0.0 E
        b"A*2E\r\n",
        gps(
            utc_ns=utc_ns(1999, 12, 31, 23, 59, 59, 995_000_000),
            lat_deg=-0.0,
            lon_deg=-180.0,
            cog_deg=359.999,
            mag_var_deg=-0.0,
        ),
        nm.Options(),
        dict(utc_s=0.0, date=dt.date(2000, 1, 1), lat_deg=0.0, lon_deg=-180.0, cog_deg=0.0, mag_var_deg=0.0),
    ),
    Golden(
        "GGA",  # 59.99996 min rounds to 60.0000: carries into the degrees (45 deg 00.0000, not 44 deg 60.0000)
        b"$GPGGA,235959.99,"  # UTC
        b"4500.0000,S,"  # lat 44 deg 59.99996 min S
        b"00100.0000,E,"  # lon 0 deg 59.99996 min E -> 1 deg 00.0000
        b"4,12,0.5,"  # RTK fixed, satellites, HDOP
        b"0.0,M,"  # altitude -0.04 m prints 0.0, never -0.0
        b"0.0,M,"  # separation
        b","  # DGPS
        b"*43\r\n",
        gps(
            utc_ns=utc_ns(2020, 2, 29, 23, 59, 59, 990_000_000),
            lat_deg=-(44 + 59.99996 / 60),
            lon_deg=59.99996 / 60,
            fix_quality=4,
            num_sats=12,
            hdop=0.5,
            alt_msl_m=-0.04,
            geoid_sep_m=0.0,
        ),
        nm.Options(),
        dict(lat_deg=-45.0, lon_deg=1.0, fix_quality=4, alt_msl_m=0.0, utc_s=86399.99),
    ),
]


@pytest.mark.parametrize("g", GOLDEN, ids=lambda g: g.wire.split(b",")[0].decode() + "-" + g.wire[-5:-3].decode())
def test_encoder_writes_the_golden_bytes(g: Golden) -> None:
    assert nm.ENCODERS[g.name](g.sample, g.options) == g.wire
    assert isinstance(g.sample, nm.SAMPLE_TYPES[g.name])


@pytest.mark.parametrize("g", GOLDEN, ids=lambda g: g.wire.split(b",")[0].decode() + "-" + g.wire[-5:-3].decode())
def test_parser_reads_the_golden_values(g: Golden) -> None:
    assert int(g.wire[-4:-2], 16) == xor_checksum(g.wire)  # the hand-written checksum is the XOR
    msg = nm.decode(g.wire)
    assert type(msg).__name__.upper() == g.name
    assert msg.raw == g.wire.rstrip(b"\r\n")
    assert_fields(msg, g.expected)
    # the push parser agrees with the strict decode, fed one byte at a time
    parser = nm.make_parser(g.options)
    got = [m for b in g.wire for m in parser.feed(bytes([b]))]
    assert repr(got) == repr([msg])  # repr: nan fields compare equal
    assert parser.stats.error_count == 0


SPEC_VECTORS = [
    b"$GNGGA,001043.00,4404.14036,N,12118.85961,W,1,12,0.98,1113.0,M,-21.3,M*47",
    b"$GNRMC,001031.00,A,4404.13993,N,12118.86023,W,0.146,,100117,,,A*7B",
    b"$GPVTG,220.86,T,,M,2.550,N,4.724,K,A*34",
    b"$GPZDA,160012.71,11,03,2004,-1,00*7D",
    b"$GPGST,182141.000,15.5,15.3,7.2,21.8,0.9,0.5,0.8*54",
    b"$GNGSA,A,3,80,71,73,79,69,,,,,,,,1.83,1.09,1.47*17",
    b"$GPHDT,274.07,T*03",
    b"$SDDBT,7.8,f,2.4,M,1.3,F*0D",
    b"$INDPT,2.3,0.0*46",
    b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47",
]


def test_every_spec_checksum_vector_is_a_golden_case() -> None:
    """The spec's ten vectors (copied verbatim from protocols.md) are all encoded above, byte for byte."""
    wires = {g.wire.rstrip(b"\r\n") for g in GOLDEN}
    assert set(SPEC_VECTORS) <= wires
    assert {g.name for g in GOLDEN} == set(nm.ENCODERS)  # and every message type has a golden


def test_encoders_keep_to_82_bytes_and_crlf() -> None:
    for g in GOLDEN:
        assert g.wire.endswith(b"\r\n") and len(g.wire) <= 82


def test_too_long_a_sentence_is_a_config_error_not_a_silent_overrun() -> None:
    # 9 decimals of minutes (RTK style) and 4-decimal seconds push RMC past 82 bytes
    s = gps(utc_ns=0, lat_deg=-89.5, lon_deg=-179.5, sog_m_s=10.0, cog_deg=123.0, mag_var_deg=-13.0)
    o = nm.Options(latlon_decimals=9, time_decimals=4, speed_decimals=4, version="4.1")
    with pytest.raises(ConfigError, match="max_length"):
        nm.encode_rmc(s, o)
    line = nm.encode_rmc(
        s, nm.Options(latlon_decimals=9, time_decimals=4, speed_decimals=4, version="4.1", max_length=93)
    )
    assert 82 < len(line) <= 93
    assert nm.decode(line).lat_deg == pytest.approx(s.lat_deg, abs=1e-11)


def test_lowercase_checksum_option() -> None:
    o = nm.Options(lowercase_checksum=True, talker="HE")
    line = nm.encode_hdt(HeadingSample(0, 10.0, NAN), o)
    assert line == b"$HEHDT,10.0,T*1e\r\n"  # XOR of "HEHDT,10.0,T" is 0x1E
    assert nm.decode(line, o).heading_true_deg == 10.0
    # the case is part of what a device sends: the other case is a corruption (a flip of bit 5)
    with pytest.raises(DecodeError, match="malformed checksum"):
        nm.decode(line)
    with pytest.raises(DecodeError, match="malformed checksum"):
        nm.decode(line[:-4] + b"1E\r\n", o)


@pytest.mark.parametrize(
    ("d", "match"),
    [
        ({"talker": "gp"}, "options.talker: expected two uppercase letters"),
        ({"version": "5.0"}, "options.version: expected one of"),
        ({"latlon_decimals": 12}, "options.latlon_decimals: expected 1..9"),
        ({"latlon_decimals": 0}, "options.latlon_decimals: expected 1..9"),
        ({"sats_zero_pad": 1}, "options.sats_zero_pad: expected bool"),
        ({"time_decimals": 2.0}, "options.time_decimals: expected int"),
        ({"nmea_version": "2.3"}, "options.nmea_version: expected one of talker"),
        ({"max_length": 40}, "options.max_length: expected 82..256"),
    ],
)
def test_options_from_dict_rejects_bad_keys_in_one_line(d: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match) as info:
        nm.options_from_dict(d, "gps.toml")
    assert str(info.value).startswith("gps.toml: options.") and "\n" not in str(info.value)


def test_options_from_dict_builds_the_same_options() -> None:
    o = nm.options_from_dict({"talker": "GN", "version": "4.11", "dpt_offset_m": 1, "sats_zero_pad": False}, "x")
    assert o == nm.Options(talker="GN", version="4.11", dpt_offset_m=1.0, sats_zero_pad=False)
    assert isinstance(o.dpt_offset_m, float)


@pytest.mark.parametrize(
    "line",
    [
        b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*46",  # checksum off by one
        b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",  # no checksum
        b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*4",  # truncated checksum
        b"$GPHDT,274.07,T*03\r\n$GPHDT,274.07,T*03\r\n",  # two sentences
        b"GPHDT,274.07,T*03",  # no start
        b"",  # nothing
    ],
)
def test_decode_rejects_bad_framing(line: bytes) -> None:
    with pytest.raises(DecodeError):
        nm.decode(line)


@pytest.mark.parametrize(
    "body",
    [
        b"GPHDT,274.07,X",  # wrong unit letter
        b"GPHDT,274.07",  # too few fields
        b"GPHDT,274.07,T,1",  # too many fields
        b"GPGLL,4860.000,N,01131.000,E,123519,A",  # 60 minutes
        b"GPGLL,9100.000,N,01131.000,E,123519,A",  # 91 degrees
        b"GPGLL,4807.038,Q,01131.000,E,123519,A",  # hemisphere Q
        b"GPGLL,807.038,N,01131.000,E,123519,A",  # leading zero of the degrees dropped
        b"GPRMC,123519,A,4807.038,N,01131.000,E,nan,,230394,,",  # float() would take nan
        b"GPRMC,123519,A,4807.038,N,01131.000,E,1e3,,230394,,",  # nor exponents
        b"GPRMC,126519,A,4807.038,N,01131.000,E,1.0,,230394,,",  # minute 65
        b"GPRMC,123519,A,4807.038,N,01131.000,E,1.0,,230394,,,AB",  # two-letter mode
        b"GPZDA,160012.71,30,02,2004,-1,00",  # 30 February
        b"GPRMC,123519,A,4807.038,N,01131.000,E,1.0,,310294,,",  # 31 February
        b"GPGSA,A,3,x1,,,,,,,,,,,,1.0,1.0,1.0",  # satellite ID not a number
    ],
)
def test_decode_rejects_bad_fields_even_with_a_good_checksum(body: bytes) -> None:
    line = b"$" + body + b"*" + HEX_UPPER[xor_checksum(b"$" + body + b"*")]
    with pytest.raises(DecodeError, match=body[2:5].decode()):
        nm.decode(line)


def test_checksum_fold_equals_the_plain_xor_for_every_length() -> None:
    import numpy as np

    from hil_bridge.codecs.nmea_framing import checksum

    rng = np.random.default_rng(7)
    for n in range(300):  # across the 128-byte switch between the integer fold and the loop
        body = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert checksum(body) == xor_checksum(b"$" + body + b"*")


def test_other_sentences_pass_through_as_raw_sentences() -> None:
    from hil_bridge.codecs.nmea_framing import RawSentence

    gsv = b"$GPGSV,3,3,11,06,01,064,00,13,09,132,00,15,10,164,00*41\r\n"  # garmin15x.log
    pgrme = b"$PGRME,7.6,M,41.7,M,42.4,M*2F\r\n"  # Garmin proprietary
    for line in (gsv, pgrme):
        m = nm.decode(line)
        assert isinstance(m, RawSentence) and m.raw == line.rstrip()
    assert nm.decode(gsv).kind == "GSV" and nm.decode(pgrme).address == "PGRME"
