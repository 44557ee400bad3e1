"""Kongsberg KMALL: the datagrams EM multibeam echosounders send over UDP and K-Controller logs as ``.kmall``.

Source: Kongsberg Maritime, "EM datagrams on *.kmall format", document 410224, as the public C header
``EMdgmFormat.h`` (Rev F beta, 2018-10-17) that Kongsberg distributes with it; field layouts checked
against the independent reader pykmall (UNH CCOM/JHC, ``KMALL/kmall.py``), which the tests run on our
bytes. Every datagram is little-endian, 4-byte aligned, and framed by its length::

    u32 numBytesDgm | EMdgmHeader (type "#MRZ", version, systemID, echoSounderID, UTC s + ns) | body | u32 numBytesDgm

(the length counts both length fields). A ``.kmall`` file is the datagrams one after the other; on
the network each datagram is one UDP datagram. This module writes:

* ``#IIP`` installation parameters and ``#IOP`` runtime parameters (text, as K-Controller writes them:
  ``KEY:value`` groups separated by commas, ``Name: value`` lines);
* ``#SPO`` position (corrected lat/lon, speed, course, and the raw GGA sentence it came from);
* ``#SKM`` attitude in the KM binary format (one ``#KMB`` sample per ping, with delayed heave);
* ``#SVP`` the sound-speed profile used (format ``S01``, CTD: depth, speed, temperature, salinity);
* ``#MRZ`` (version 0) ping info, one tx sector, rx info and one sounding per beam; no extra
  detections and no seabed image samples. Soundings: ``x/y/z_reRefPoint_m`` in the surface
  coordinate system from the reference point (the transducer here), ``delta{Latitude,Longitude}_deg``
  from the ping's position; depth below the waterline = ``z_reRefPoint_m - z_waterLevelReRefPoint_m``.
  A beam without a detection has ``detectionType`` 2 (rejected), ``detectionMethod`` 0 and zeros.

Each struct is ONE table of ``(field, struct code)`` rows shared by the encoder and the decoder; the
soundings go through a numpy structured dtype built from their table. A datagram larger than a UDP
packet (more than about 540 beams) would be split by the echosounder into ``numOfDgms`` partitions;
this encoder always writes one partition and refuses datagrams over 65,507 bytes for UDP only at
the transport (files may hold larger ones, as K-Controller's do).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from hil_bridge.codecs.base import PushParser, Step
from hil_bridge.codecs.common import bounded, choice, options_reader
from hil_bridge.errors import DecodeError
from sim_core.samples import MultibeamSample

__all__ = [
    "ENCODERS",
    "PROTOCOL",
    "SAMPLE_TYPES",
    "SOUNDING",
    "SOUNDING_DTYPE",
    "DgmType",
    "KmallDatagram",
    "KmallParser",
    "Options",
    "decode",
    "encode_datagram",
    "make_parser",
    "options_from_dict",
    "soundings_geographic",
]

PROTOCOL = "kmall"
MAX_DATAGRAM = 4 * 1024 * 1024
"""Longest datagram the parser accepts (MAX_NUM_BEAMS soundings and seabed image fit well inside)."""


class DgmType(StrEnum):
    """The datagram types this codec writes (any ``#`` + three capitals is parsed)."""

    IIP = "#IIP"
    IOP = "#IOP"
    SPO = "#SPO"
    SKM = "#SKM"
    SVP = "#SVP"
    MRZ = "#MRZ"


Table = tuple[tuple[str, str], ...]

HEADER: Table = (
    ("numBytesDgm", "I"), ("dgmType", "4s"), ("dgmVersion", "B"), ("systemID", "B"),
    ("echoSounderID", "H"), ("time_sec", "I"), ("time_nanosec", "I"),
)
"""EMdgmHeader_def (20 bytes)."""
PARTITION: Table = (("numOfDgms", "H"), ("dgmNum", "H"))
"""EMdgmMpartition_def."""
M_BODY: Table = (
    ("numBytesCmnPart", "H"), ("pingCnt", "H"), ("rxFansPerPing", "B"), ("rxFanIndex", "B"),
    ("swathsPerPing", "B"), ("swathAlongPosition", "B"), ("txTransducerInd", "B"), ("rxTransducerInd", "B"),
    ("numRxTransducers", "B"), ("algorithmType", "B"),
)
"""EMdgmMbody_def (12 bytes)."""
PING_INFO: Table = (
    ("numBytesInfoData", "H"), ("padding0", "H"), ("pingRate_Hz", "f"), ("beamSpacing", "B"),
    ("depthMode", "B"), ("subDepthMode", "B"), ("distanceBtwSwath", "B"), ("detectionMode", "B"),
    ("pulseForm", "B"), ("padding1", "H"), ("frequencyMode_Hz", "f"), ("freqRangeLowLim_Hz", "f"),
    ("freqRangeHighLim_Hz", "f"), ("maxTotalTxPulseLength_sec", "f"), ("maxEffTxPulseLength_sec", "f"),
    ("maxEffTxBandWidth_Hz", "f"), ("absCoeff_dBPerkm", "f"), ("portSectorEdge_deg", "f"),
    ("starbSectorEdge_deg", "f"), ("portMeanCov_deg", "f"), ("stbdMeanCov_deg", "f"), ("portMeanCov_m", "h"),
    ("starbMeanCov_m", "h"), ("modeAndStabilisation", "B"), ("runtimeFilter1", "B"), ("runtimeFilter2", "H"),
    ("pipeTrackingStatus", "I"), ("transmitArraySizeUsed_deg", "f"), ("receiveArraySizeUsed_deg", "f"),
    ("transmitPower_dB", "f"), ("SLrampUpTimeRemaining", "H"), ("padding2", "H"), ("yawAngle_deg", "f"),
    ("numTxSectors", "H"), ("numBytesPerTxSector", "H"), ("headingVessel_deg", "f"),
    ("soundSpeedAtTxDepth_mPerSec", "f"), ("txTransducerDepth_m", "f"), ("z_waterLevelReRefPoint_m", "f"),
    ("x_kmallToall_m", "f"), ("y_kmallToall_m", "f"), ("latLongInfo", "B"), ("posSensorStatus", "B"),
    ("attitudeSensorStatus", "B"), ("padding3", "B"), ("latitude_deg", "d"), ("longitude_deg", "d"),
    ("ellipsoidHeightReRefPoint_m", "f"),
)
"""EMdgmMRZ_pingInfo_def, datagram version 0 (144 bytes)."""
TX_SECTOR: Table = (
    ("txSectorNumb", "B"), ("txArrNumber", "B"), ("txSubArray", "B"), ("padding0", "B"),
    ("sectorTransmitDelay_sec", "f"), ("tiltAngleReTx_deg", "f"), ("txNominalSourceLevel_dB", "f"),
    ("txFocusRange_m", "f"), ("centreFreq_Hz", "f"), ("signalBandWidth_Hz", "f"), ("totalSignalLength_sec", "f"),
    ("pulseShading", "B"), ("signalWaveForm", "B"), ("padding1", "H"),
)
"""EMdgmMRZ_txSectorInfo_def, version 0 (36 bytes)."""
RX_INFO: Table = (
    ("numBytesRxInfo", "H"), ("numSoundingsMaxMain", "H"), ("numSoundingsValidMain", "H"),
    ("numBytesPerSounding", "H"), ("WCSampleRate", "f"), ("seabedImageSampleRate", "f"), ("BSnormal_dB", "f"),
    ("BSoblique_dB", "f"), ("extraDetectionAlarmFlag", "H"), ("numExtraDetections", "H"),
    ("numExtraDetectionClasses", "H"), ("numBytesPerClass", "H"),
)
"""EMdgmMRZ_rxInfo_def (32 bytes)."""
SOUNDING: Table = (
    ("soundingIndex", "H"), ("txSectorNumb", "B"), ("detectionType", "B"), ("detectionMethod", "B"),
    ("rejectionInfo1", "B"), ("rejectionInfo2", "B"), ("postProcessingInfo", "B"), ("detectionClass", "B"),
    ("detectionConfidenceLevel", "B"), ("padding", "H"), ("rangeFactor", "f"), ("qualityFactor", "f"),
    ("detectionUncertaintyVer_m", "f"), ("detectionUncertaintyHor_m", "f"), ("detectionWindowLength_sec", "f"),
    ("echoLength_sec", "f"), ("WCBeamNumb", "H"), ("WCrange_samples", "H"), ("WCNomBeamAngleAcross_deg", "f"),
    ("meanAbsCoeff_dBPerkm", "f"), ("reflectivity1_dB", "f"), ("reflectivity2_dB", "f"),
    ("receiverSensitivityApplied_dB", "f"), ("sourceLevelApplied_dB", "f"), ("BScalibration_dB", "f"),
    ("TVG_dB", "f"), ("beamAngleReRx_deg", "f"), ("beamAngleCorrection_deg", "f"), ("twoWayTravelTime_sec", "f"),
    ("twoWayTravelTimeCorrection_sec", "f"), ("deltaLatitude_deg", "f"), ("deltaLongitude_deg", "f"),
    ("z_reRefPoint_m", "f"), ("y_reRefPoint_m", "f"), ("x_reRefPoint_m", "f"), ("beamIncAngleAdj_deg", "f"),
    ("realTimeCleanInfo", "H"), ("SIstartRange_samples", "H"), ("SIcentreSample", "H"), ("SInumSamples", "H"),
)
"""EMdgmMRZ_sounding_def (120 bytes), repeated numSoundingsMaxMain times."""
S_COMMON: Table = (("numBytesCmnPart", "H"), ("sensorSystem", "H"), ("sensorStatus", "H"), ("padding", "H"))
"""EMdgmScommon_def: the common part of the sensor datagrams."""
SPO_DATA: Table = (
    ("timeFromSensor_sec", "I"), ("timeFromSensor_nanosec", "I"), ("posFixQuality_m", "f"),
    ("correctedLat_deg", "d"), ("correctedLong_deg", "d"), ("speedOverGround_mPerSec", "f"),
    ("courseOverGround_deg", "f"), ("ellipsoidHeightReRefPoint_m", "f"),
)
"""EMdgmSPOdataBlock_def before the raw sensor text (40 bytes)."""
SKM_INFO: Table = (
    ("numBytesInfoPart", "H"), ("sensorSystem", "B"), ("sensorStatus", "B"), ("sensorInputFormat", "H"),
    ("numSamplesArray", "H"), ("numBytesPerSample", "H"), ("sensorDataContents", "H"),
)
"""EMdgmSKMinfo_def (12 bytes)."""
KM_BINARY: Table = (
    ("dgmType", "4s"), ("numBytesDgm", "H"), ("dgmVersion", "H"), ("time_sec", "I"), ("time_nanosec", "I"),
    ("status", "I"), ("latitude_deg", "d"), ("longitude_deg", "d"), ("ellipsoidHeight_m", "f"), ("roll_deg", "f"),
    ("pitch_deg", "f"), ("heading_deg", "f"), ("heave_m", "f"), ("rollRate", "f"), ("pitchRate", "f"),
    ("yawRate", "f"), ("velNorth", "f"), ("velEast", "f"), ("velDown", "f"), ("latitudeError_m", "f"),
    ("longitudeError_m", "f"), ("ellipsoidalHeightError_m", "f"), ("rollError_deg", "f"), ("pitchError_deg", "f"),
    ("headingError_deg", "f"), ("heaveError_m", "f"), ("northAcceleration", "f"), ("eastAcceleration", "f"),
    ("downAcceleration", "f"),
)
"""KMbinary_def ("#KMB", 120 bytes)."""
KM_DELAYED_HEAVE: Table = (("time_sec", "I"), ("time_nanosec", "I"), ("delayedHeave_m", "f"))
"""KMdelayedHeave_def (12 bytes)."""
SVP_COMMON: Table = (
    ("numBytesCmnPart", "H"), ("numSamples", "H"), ("sensorFormat", "4s"), ("time_sec", "I"),
    ("latitude_deg", "d"), ("longitude_deg", "d"),
)
"""EMdgmSVP_def before its points (28 bytes)."""
SVP_POINT: Table = (
    ("depth_m", "f"), ("soundVelocity_mPerSec", "f"), ("padding", "I"), ("temp_C", "f"), ("salinity", "f"),
)
"""EMdgmSVPpoint_def (20 bytes)."""
I_COMMON: Table = (("numBytesCmnPart", "H"), ("info", "H"), ("status", "H"))
"""EMdgmIIP_def / EMdgmIOP_def before their text."""

_NP = {"B": "u1", "H": "<u2", "h": "<i2", "I": "<u4", "f": "<f4", "d": "<f8"}


def _struct(table: Table) -> struct.Struct:
    return struct.Struct("<" + "".join(code for _, code in table))


def _dtype(table: Table) -> np.dtype[Any]:
    return np.dtype([(name, _NP[code]) for name, code in table])


_S = {id(t): _struct(t) for t in (HEADER, PARTITION, M_BODY, PING_INFO, TX_SECTOR, RX_INFO, S_COMMON, SPO_DATA,
                                   SKM_INFO, KM_BINARY, KM_DELAYED_HEAVE, SVP_COMMON, I_COMMON)}
SOUNDING_DTYPE = _dtype(SOUNDING)
SVP_DTYPE = _dtype(SVP_POINT)
assert SOUNDING_DTYPE.itemsize == 120 and _S[id(PING_INFO)].size == 144 and _S[id(KM_BINARY)].size == 120


def _pack(table: Table, values: Mapping[str, Any]) -> bytes:
    return _S[id(table)].pack(*(values[name] for name, _ in table))


def _unpack(table: Table, data: bytes | memoryview, offset: int) -> tuple[dict[str, Any], int]:
    s = _S[id(table)]
    if offset + s.size > len(data):
        raise DecodeError(f"datagram too short for {len(table)}-field struct at byte {offset}")
    vals = s.unpack_from(data, offset)
    return {name: v for (name, _), v in zip(table, vals, strict=True)}, offset + s.size


# --------------------------------------------------------------------------------------------- options


@dataclass(frozen=True)
class KmallOptions:
    """What the echosounder's installation and runtime settings say (profile ``[options]``)."""

    echo_sounder_id: int = bounded(2040, 0, 65535)
    """EM model number in every header (2040, 2045, 712, 304, ...)."""
    system_id: int = bounded(0, 0, 255)
    model: str = "EM2040"
    serial_number: int = bounded(10001, 0, 999999)
    frequency_hz: float = bounded(300000.0, 1000.0, 1.0e6)
    pulse_length_s: float = bounded(0.0002, 1.0e-6, 0.1)
    source_level_db: float = bounded(210.0, 100.0, 250.0)
    absorption_db_per_km: float = bounded(60.0, 0.0, 500.0)
    beam_spacing: str = choice("equiangular", ("equidistant", "equiangular", "high_density"))
    depth_mode: int = bounded(1, 0, 107)
    simulator: bool = False
    """Add 100 to ``detectionMode`` as an EM running in simulation mode does."""
    pitch_stabilised: bool = False
    tx_array_deg: float = bounded(1.0, 0.1, 30.0)
    rx_array_deg: float = bounded(1.0, 0.1, 30.0)
    sample_rate_hz: float = bounded(30000.0, 100.0, 1.0e6)
    """Range sampling rate (water-column range in samples)."""
    max_angle_deg: float = bounded(65.0, 1.0, 90.0)
    """The operator's swath limit per side (#IOP)."""
    position_fix_quality_m: float = bounded(0.5, 0.0, 1000.0)


Options = KmallOptions
options_from_dict = options_reader(KmallOptions)

_SPACING = {"equidistant": 0, "equiangular": 1, "high_density": 2}


# --------------------------------------------------------------------------------------------- datagrams


@dataclass(frozen=True)
class KmallDatagram:
    """One decoded datagram: header fields, its structs as dicts, soundings as a structured array.

    ``parts`` holds the structs by name (``partition``, ``cmnPart``, ``pingInfo``, ``txSectors`` (a
    list), ``rxInfo``, ``info``, ``data``, ``samples`` (list of (KMB, delayed heave) for #SKM)).
    ``soundings`` (#MRZ) has the fields of :data:`SOUNDING`; ``points`` (#SVP) those of ``SVP_POINT``;
    ``text`` the text of #IIP, #IOP and #SPO's raw sensor data; ``tail`` any bytes this decoder does not
    know (seabed image samples, datagram types it does not decode), kept so that re-encoding is exact.
    """

    kind: str
    version: int
    system_id: int
    echo_sounder_id: int
    time_ns: int
    parts: dict[str, Any] = field(default_factory=dict)
    soundings: npt.NDArray[Any] | None = None
    points: npt.NDArray[Any] | None = None
    text: bytes = b""
    tail: bytes = b""

    @property
    def time_s(self) -> float:
        return self.time_ns / 1e9


def _frame(kind: str, version: int, system_id: int, echo_id: int, time_ns: int, body: bytes) -> bytes:  # noqa: PLR0917
    n = 20 + len(body) + 4
    sec, ns = divmod(int(time_ns), 1_000_000_000)
    head = _pack(HEADER, {"numBytesDgm": n, "dgmType": kind.encode("ascii"), "dgmVersion": version,
                          "systemID": system_id, "echoSounderID": echo_id, "time_sec": sec, "time_nanosec": ns})
    return head + body + struct.pack("<I", n)


def _pad4(b: bytes, fill: bytes = b"\0") -> bytes:
    return b + fill * (-len(b) % 4)


def encode_datagram(d: KmallDatagram) -> bytes:
    """The bytes of a datagram from its parts (the inverse of :func:`decode`, exact for what it decodes)."""
    p = d.parts
    if d.kind == DgmType.MRZ:
        assert d.soundings is not None
        body = (_pack(PARTITION, p["partition"]) + _pack(M_BODY, p["cmnPart"]) + _pack(PING_INFO, p["pingInfo"])
                + b"".join(_pack(TX_SECTOR, s) for s in p["txSectors"]) + _pack(RX_INFO, p["rxInfo"])
                + d.soundings.astype(SOUNDING_DTYPE).tobytes() + d.tail)
    elif d.kind == DgmType.SPO:
        body = _pack(S_COMMON, p["cmnPart"]) + _pack(SPO_DATA, p["data"]) + d.text + d.tail
    elif d.kind == DgmType.SKM:
        body = _pack(SKM_INFO, p["info"]) + b"".join(
            _pack(KM_BINARY, k) + _pack(KM_DELAYED_HEAVE, h) for k, h in p["samples"]) + d.tail
    elif d.kind == DgmType.SVP:
        assert d.points is not None
        body = _pack(SVP_COMMON, p["cmnPart"]) + d.points.astype(SVP_DTYPE).tobytes() + d.tail
    elif d.kind in (DgmType.IIP, DgmType.IOP):
        body = _pack(I_COMMON, p["cmnPart"]) + d.text + d.tail
    else:
        body = d.tail
    return _frame(d.kind, d.version, d.system_id, d.echo_sounder_id, d.time_ns, body)


def _decode_body(kind: str, body: memoryview) -> tuple[dict[str, Any], Any, Any, bytes, bytes]:
    parts: dict[str, Any] = {}
    soundings = points = None
    text = b""
    off = 0
    if kind == DgmType.MRZ:
        parts["partition"], off = _unpack(PARTITION, body, off)
        parts["cmnPart"], off = _unpack(M_BODY, body, off)
        if parts["cmnPart"]["numBytesCmnPart"] != 12:
            raise DecodeError("MRZ: unsupported common part size")
        parts["pingInfo"], off = _unpack(PING_INFO, body, off)
        pi = parts["pingInfo"]
        if pi["numBytesInfoData"] != 144 or pi["numBytesPerTxSector"] != 36:
            raise DecodeError("MRZ: only datagram version 0 struct sizes are decoded")
        parts["txSectors"] = []
        for _ in range(pi["numTxSectors"]):
            s, off = _unpack(TX_SECTOR, body, off)
            parts["txSectors"].append(s)
        parts["rxInfo"], off = _unpack(RX_INFO, body, off)
        rx = parts["rxInfo"]
        if rx["numBytesPerSounding"] != 120 or rx["numBytesRxInfo"] != 32 or rx["numExtraDetectionClasses"]:
            raise DecodeError("MRZ: unsupported rx info or sounding size")
        n = rx["numSoundingsMaxMain"] + rx["numExtraDetections"]
        end = off + 120 * n
        if end > len(body):
            raise DecodeError("MRZ: soundings run past the end of the datagram")
        soundings = np.frombuffer(body[off:end], dtype=SOUNDING_DTYPE).copy()
        off = end
    elif kind == DgmType.SPO:
        parts["cmnPart"], off = _unpack(S_COMMON, body, off)
        parts["data"], off = _unpack(SPO_DATA, body, off)
        text, off = bytes(body[off:]), len(body)
    elif kind == DgmType.SKM:
        parts["info"], off = _unpack(SKM_INFO, body, off)
        info = parts["info"]
        if info["numBytesInfoPart"] != 12 or info["numBytesPerSample"] != 132:
            raise DecodeError("SKM: unsupported info or sample size")
        samples = []
        for _ in range(info["numSamplesArray"]):
            k, off = _unpack(KM_BINARY, body, off)
            h, off = _unpack(KM_DELAYED_HEAVE, body, off)
            samples.append((k, h))
        parts["samples"] = samples
    elif kind == DgmType.SVP:
        parts["cmnPart"], off = _unpack(SVP_COMMON, body, off)
        n = parts["cmnPart"]["numSamples"]
        end = off + 20 * n
        if end > len(body):
            raise DecodeError("SVP: points run past the end of the datagram")
        points = np.frombuffer(body[off:end], dtype=SVP_DTYPE).copy()
        off = end
    elif kind in (DgmType.IIP, DgmType.IOP):
        parts["cmnPart"], off = _unpack(I_COMMON, body, off)
        n = parts["cmnPart"]["numBytesCmnPart"]
        if n < 6 or n > len(body):
            raise DecodeError(f"{kind}: bad numBytesCmnPart {n}")
        text, off = bytes(body[6:n]), n
    return parts, soundings, points, text, bytes(body[off:])


def _decode_one(data: bytes | bytearray | memoryview) -> KmallDatagram:
    mv = memoryview(data)
    h, _ = _unpack(HEADER, mv, 0)
    n = h["numBytesDgm"]
    if n != len(mv) or n < 24:
        raise DecodeError(f"length field {n} does not match the {len(mv)} bytes")
    (tail_len,) = struct.unpack_from("<I", mv, n - 4)
    if tail_len != n:
        raise DecodeError("trailing length does not match the leading one")
    kind = h["dgmType"].decode("ascii", "replace")
    parts, sound, points, text, tail = _decode_body(kind, mv[20 : n - 4])
    return KmallDatagram(kind, h["dgmVersion"], h["systemID"], h["echoSounderID"],
                         h["time_sec"] * 1_000_000_000 + h["time_nanosec"], parts, sound, points, text, tail)


def _is_type(buf: bytearray | bytes, i: int) -> bool:
    return buf[i] == 0x23 and all(0x41 <= c <= 0x5A for c in buf[i + 1 : i + 4])


class KmallParser(PushParser[KmallDatagram]):
    """Datagrams from a byte stream (a file read in chunks, UDP payloads); resynchronises on ``#XYZ``."""

    max_buffer = 2 * MAX_DATAGRAM

    def _next(self, buf: bytearray, pos: int) -> Step[KmallDatagram]:
        n = len(buf)
        if n - pos < 8:
            return Step(0)
        if not _is_type(buf, pos + 4):
            i = pos + 5
            while True:
                i = buf.find(b"#", i)
                if i < 0 or i + 4 > n:
                    keep = 7 if i < 0 else n - (i - 4)
                    return Step(max(0, n - pos - keep)) if n - pos > keep else Step(0)
                if _is_type(buf, i):
                    return Step(i - 4 - pos) if i - 4 > pos else Step(1)
                i += 1
        (length,) = struct.unpack_from("<I", buf, pos)
        if length < 24 or length > MAX_DATAGRAM:
            return Step(1, error="bad length field")
        if n - pos < length:
            return Step(0)
        (tail,) = struct.unpack_from("<I", buf, pos + length - 4)
        if tail != length:
            return Step(1, error="trailing length mismatch")
        try:
            return Step(length, message=_decode_one(bytes(buf[pos : pos + length])))
        except DecodeError as exc:
            return Step(length, error=str(exc))


def make_parser(options: KmallOptions | None = None) -> KmallParser:
    return KmallParser()


def decode(data: bytes, options: KmallOptions | None = None) -> KmallDatagram:
    """Exactly one datagram; DecodeError otherwise."""
    return _decode_one(bytes(data))


# --------------------------------------------------------------------------------------------- encoders


def _f(x: float) -> float:
    return 0.0 if not math.isfinite(x) else float(x)


def _install_text(opt: KmallOptions) -> str:
    # K-Controller's layout: comma-separated KEY:value groups, device groups as KEY:a=1;b=2
    return (
        f"OSCV:hil-bridge,EMXV:{opt.model},PU_0,SN={opt.serial_number},IP=127.0.0.1:0xffffff00,UDP=1997,"
        f"TYPE=simulated,KMALL:Rev F,SYSTEM:simulated by hil-bridge,\n"
        f"TRAI_HD1:N={opt.serial_number};X=0.000;Y=0.000;Z=0.000;R=0.000;P=0.000;H=0.000,\n"
        "POSI_1:X=0.000;Y=0.000;Z=0.000;D=0.000;G=WGS84;T=PU;C=ON;F=GGA;Q=ON;I=NET;U=ACTIVE,\n"
        "ATTI_1:X=0.000;Y=0.000;Z=0.000;R=0.000;P=0.000;H=0.000;D=0.000;M=RP;F=KMB;I=NET;U=ACTIVE,\n"
    )


def _runtime_text(opt: KmallOptions) -> str:
    return (
        "\nSector coverage\n"
        f"Max angle Port: {opt.max_angle_deg:.1f}\nMax angle Starboard: {opt.max_angle_deg:.1f}\n"
        "Angular Coverage Mode: Auto\n"
        f"Beam Spacing: {opt.beam_spacing}\n"
        f"Pitch stabilisation: {'On' if opt.pitch_stabilised else 'Off'}\n"
        f"Ping frequency: {opt.frequency_hz / 1000:.0f} kHz\n"
    )


def _text_dgm(kind: str, text: str, s: MultibeamSample, opt: KmallOptions) -> bytes:
    # padded to the 4-byte alignment with separators the text format ignores (an empty group or line)
    raw = _pad4(text.encode("utf-8"), b"," if kind == DgmType.IIP else b"\n")
    body = _pack(I_COMMON, {"numBytesCmnPart": 6 + len(raw), "info": 0, "status": 0}) + raw
    return _frame(kind, 1, opt.system_id, opt.echo_sounder_id, s.utc_ns, body)


def encode_iip(s: MultibeamSample, opt: KmallOptions) -> bytes:
    """#IIP: installation parameters (model, serial number, sensors) as text."""
    return _text_dgm(DgmType.IIP, _install_text(opt), s, opt)


def encode_iop(s: MultibeamSample, opt: KmallOptions) -> bytes:
    """#IOP: runtime parameters as the operator set them, as text."""
    return _text_dgm(DgmType.IOP, _runtime_text(opt), s, opt)


def _gga(s: MultibeamSample) -> str:
    t = (s.utc_ns // 10_000_000) % 8_640_000  # hundredths of a second of the day
    hh, rem = divmod(t, 360_000)
    mm, rem = divmod(rem, 6000)
    lat, lon = abs(s.lat_deg), abs(s.lon_deg)
    body = (f"INGGA,{hh:02d}{mm:02d}{rem / 100:05.2f},{int(lat):02d}{(lat - int(lat)) * 60:09.6f},"
            f"{'N' if s.lat_deg >= 0 else 'S'},{int(lon):03d}{(lon - int(lon)) * 60:09.6f},"
            f"{'E' if s.lon_deg >= 0 else 'W'},1,12,0.9,{-s.transducer_depth_m:.2f},M,0.00,M,,")
    ck = 0
    for ch in body.encode("ascii"):
        ck ^= ch
    return f"${body}*{ck:02X}\r\n"


def encode_spo(s: MultibeamSample, opt: KmallOptions) -> bytes:
    """#SPO: the corrected position of the reference point, speed and course, and the raw GGA."""
    sec, ns = divmod(int(s.utc_ns), 1_000_000_000)
    body = _pack(S_COMMON, {"numBytesCmnPart": 8, "sensorSystem": 0, "sensorStatus": 1, "padding": 0}) + _pack(
        SPO_DATA, {
            "timeFromSensor_sec": sec, "timeFromSensor_nanosec": ns, "posFixQuality_m": opt.position_fix_quality_m,
            "correctedLat_deg": s.lat_deg, "correctedLong_deg": s.lon_deg, "speedOverGround_mPerSec": _f(s.sog_m_s),
            "courseOverGround_deg": _f(s.cog_deg), "ellipsoidHeightReRefPoint_m": -s.transducer_depth_m,
        }) + _pad4(_gga(s).encode("ascii"))
    return _frame(DgmType.SPO, 0, opt.system_id, opt.echo_sounder_id, s.utc_ns, body)


def encode_skm(s: MultibeamSample, opt: KmallOptions) -> bytes:
    """#SKM: one KM binary attitude sample (roll, pitch, heading, rates, velocity) at the ping."""
    sec, ns = divmod(int(s.utc_ns), 1_000_000_000)
    kmb = {
        "dgmType": b"#KMB", "numBytesDgm": 120, "dgmVersion": 1, "time_sec": sec, "time_nanosec": ns, "status": 0,
        "latitude_deg": s.lat_deg, "longitude_deg": s.lon_deg, "ellipsoidHeight_m": -s.transducer_depth_m,
        "roll_deg": s.roll_deg, "pitch_deg": s.pitch_deg, "heading_deg": s.heading_deg, "heave_m": 0.0,
        "rollRate": s.rates_deg_s[0], "pitchRate": s.rates_deg_s[1], "yawRate": s.rates_deg_s[2],
        "velNorth": s.vel_ned_m_s[0], "velEast": s.vel_ned_m_s[1], "velDown": s.vel_ned_m_s[2],
        "latitudeError_m": 0.0, "longitudeError_m": 0.0, "ellipsoidalHeightError_m": 0.0, "rollError_deg": 0.0,
        "pitchError_deg": 0.0, "headingError_deg": 0.0, "heaveError_m": 0.0, "northAcceleration": 0.0,
        "eastAcceleration": 0.0, "downAcceleration": 0.0,
    }
    heave = {"time_sec": sec, "time_nanosec": ns, "delayedHeave_m": 0.0}
    info = {"numBytesInfoPart": 12, "sensorSystem": 0, "sensorStatus": 1, "sensorInputFormat": 1,
            "numSamplesArray": 1, "numBytesPerSample": 132, "sensorDataContents": 0b1111111}
    body = _pack(SKM_INFO, info) + _pack(KM_BINARY, kmb) + _pack(KM_DELAYED_HEAVE, heave)
    return _frame(DgmType.SKM, 1, opt.system_id, opt.echo_sounder_id, s.utc_ns, body)


def encode_svp(s: MultibeamSample, opt: KmallOptions) -> bytes:
    """#SVP: the sound-speed profile the ping used (CTD format S01 where temperature is known)."""
    n = len(s.svp_depth_m)
    pts = np.zeros(n, dtype=SVP_DTYPE)
    pts["depth_m"] = s.svp_depth_m
    pts["soundVelocity_mPerSec"] = s.svp_sound_speed_m_s
    t = np.asarray(s.svp_temperature_c, dtype=float) if s.svp_temperature_c else np.zeros(n)
    sal = np.asarray(s.svp_salinity, dtype=float) if s.svp_salinity else np.zeros(n)
    pts["temp_C"] = np.where(np.isfinite(t), t, 0.0)
    pts["salinity"] = np.where(np.isfinite(sal), sal, 0.0)
    ctd = bool(n) and bool(np.isfinite(t).all())
    cmn = {"numBytesCmnPart": 28, "numSamples": n, "sensorFormat": b"S01\0" if ctd else b"S00\0",
           "time_sec": int(s.utc_ns // 1_000_000_000), "latitude_deg": s.lat_deg, "longitude_deg": s.lon_deg}
    return _frame(DgmType.SVP, 1, opt.system_id, opt.echo_sounder_id, s.utc_ns,
                  _pack(SVP_COMMON, cmn) + pts.tobytes())


def mrz_parts(s: MultibeamSample, opt: KmallOptions) -> KmallDatagram:
    """The #MRZ of one ping as a :class:`KmallDatagram` (what :func:`encode_mrz` writes)."""
    nb = s.n_beams
    valid = np.asarray(s.valid, dtype=bool)
    ang = np.asarray(s.beam_angle_deg, dtype=float)
    y = np.asarray(s.y_m, dtype=float)
    vy = y[valid]
    va = ang[valid]
    depth = s.transducer_depth_m
    detection_mode = 100 if opt.simulator else 0
    ping_info = {
        "numBytesInfoData": 144, "padding0": 0, "pingRate_Hz": _f(s.ping_rate_hz),
        "beamSpacing": _SPACING[opt.beam_spacing], "depthMode": opt.depth_mode, "subDepthMode": 0,
        "distanceBtwSwath": 0, "detectionMode": detection_mode, "pulseForm": 0, "padding1": 0,
        "frequencyMode_Hz": opt.frequency_hz, "freqRangeLowLim_Hz": opt.frequency_hz,
        "freqRangeHighLim_Hz": opt.frequency_hz, "maxTotalTxPulseLength_sec": opt.pulse_length_s,
        "maxEffTxPulseLength_sec": opt.pulse_length_s, "maxEffTxBandWidth_Hz": 1.0 / opt.pulse_length_s,
        "absCoeff_dBPerkm": opt.absorption_db_per_km,
        "portSectorEdge_deg": float(ang.min()) if nb else 0.0, "starbSectorEdge_deg": float(ang.max()) if nb else 0.0,
        "portMeanCov_deg": float(va.min()) if va.size else 0.0, "stbdMeanCov_deg": float(va.max()) if va.size else 0.0,
        "portMeanCov_m": int(max(-32768, min(32767, round(float(vy.min()))))) if vy.size else 0,
        "starbMeanCov_m": int(max(-32768, min(32767, round(float(vy.max()))))) if vy.size else 0,
        "modeAndStabilisation": 1 if opt.pitch_stabilised else 0, "runtimeFilter1": 0, "runtimeFilter2": 0,
        "pipeTrackingStatus": 0, "transmitArraySizeUsed_deg": opt.tx_array_deg,
        "receiveArraySizeUsed_deg": opt.rx_array_deg, "transmitPower_dB": 0.0, "SLrampUpTimeRemaining": 0,
        "padding2": 0, "yawAngle_deg": 0.0, "numTxSectors": 1, "numBytesPerTxSector": 36,
        "headingVessel_deg": s.heading_deg, "soundSpeedAtTxDepth_mPerSec": s.sound_speed_tx_m_s,
        "txTransducerDepth_m": depth, "z_waterLevelReRefPoint_m": -depth, "x_kmallToall_m": 0.0,
        "y_kmallToall_m": 0.0, "latLongInfo": 1, "posSensorStatus": 0, "attitudeSensorStatus": 0, "padding3": 0,
        "latitude_deg": s.lat_deg, "longitude_deg": s.lon_deg, "ellipsoidHeightReRefPoint_m": -depth,
    }
    tx = {
        "txSectorNumb": 0, "txArrNumber": 0, "txSubArray": 0, "padding0": 0, "sectorTransmitDelay_sec": 0.0,
        "tiltAngleReTx_deg": 0.0, "txNominalSourceLevel_dB": opt.source_level_db, "txFocusRange_m": 0.0,
        "centreFreq_Hz": opt.frequency_hz, "signalBandWidth_Hz": 1.0 / opt.pulse_length_s,
        "totalSignalLength_sec": opt.pulse_length_s, "pulseShading": 0, "signalWaveForm": 0, "padding1": 0,
    }
    rx = {
        "numBytesRxInfo": 32, "numSoundingsMaxMain": nb, "numSoundingsValidMain": int(valid.sum()),
        "numBytesPerSounding": 120, "WCSampleRate": opt.sample_rate_hz, "seabedImageSampleRate": opt.sample_rate_hz,
        "BSnormal_dB": -20.0, "BSoblique_dB": -30.0, "extraDetectionAlarmFlag": 0, "numExtraDetections": 0,
        "numExtraDetectionClasses": 0, "numBytesPerClass": 0,
    }
    snd = np.zeros(nb, dtype=SOUNDING_DTYPE)
    snd["soundingIndex"] = np.arange(nb)
    snd["detectionType"] = np.where(valid, 0, 2)
    snd["detectionMethod"] = np.where(valid, np.where(np.abs(ang) < 10.0, 1, 2), 0)
    snd["rangeFactor"] = 100.0
    snd["WCBeamNumb"] = np.arange(nb)
    snd["WCNomBeamAngleAcross_deg"] = np.where(np.isfinite(ang), ang, 0.0)
    snd["meanAbsCoeff_dBPerkm"] = opt.absorption_db_per_km
    snd["sourceLevelApplied_dB"] = opt.source_level_db
    snd["reflectivity1_dB"] = np.where(valid, -25.0, 0.0)
    snd["reflectivity2_dB"] = np.where(valid, -25.0, 0.0)
    for name, values in (
        ("detectionUncertaintyVer_m", s.uncertainty_ver_m), ("detectionUncertaintyHor_m", s.uncertainty_hor_m),
        ("beamAngleReRx_deg", s.beam_angle_re_rx_deg), ("twoWayTravelTime_sec", s.two_way_travel_time_s),
        ("deltaLatitude_deg", s.delta_lat_deg), ("deltaLongitude_deg", s.delta_lon_deg), ("z_reRefPoint_m", s.z_m),
        ("y_reRefPoint_m", s.y_m), ("x_reRefPoint_m", s.x_m),
    ):
        a = np.asarray(values, dtype=float)
        snd[name] = np.where(valid & np.isfinite(a), a, 0.0)
    z_seabed = np.asarray(s.z_m, dtype=float) + depth
    with np.errstate(invalid="ignore", divide="ignore"):
        qf = 100.0 * np.asarray(s.uncertainty_ver_m, dtype=float) / z_seabed
    snd["qualityFactor"] = np.where(valid & np.isfinite(qf), qf, 0.0)
    twtt = np.asarray(s.two_way_travel_time_s, dtype=float)
    wc = np.where(valid & np.isfinite(twtt), np.minimum(twtt * opt.sample_rate_hz * 0.5, 65535), 0)
    snd["WCrange_samples"] = wc.astype(np.uint16)
    return KmallDatagram(
        DgmType.MRZ, 0, opt.system_id, opt.echo_sounder_id, s.utc_ns,
        {"partition": {"numOfDgms": 1, "dgmNum": 1},
         "cmnPart": {"numBytesCmnPart": 12, "pingCnt": s.ping % 65536, "rxFansPerPing": 1, "rxFanIndex": 0,
                     "swathsPerPing": 1, "swathAlongPosition": 0, "txTransducerInd": 0, "rxTransducerInd": 0,
                     "numRxTransducers": 1, "algorithmType": 0},
         "pingInfo": ping_info, "txSectors": [tx], "rxInfo": rx},
        soundings=snd,
    )


def encode_mrz(s: MultibeamSample, opt: KmallOptions) -> bytes:
    """#MRZ: the ping's soundings (see the module docstring)."""
    return encode_datagram(mrz_parts(s, opt))


ENCODERS: Mapping[str, Callable[[MultibeamSample, KmallOptions], bytes]] = {
    "IIP": encode_iip,
    "IOP": encode_iop,
    "SVP": encode_svp,
    "SPO": encode_spo,
    "SKM": encode_skm,
    "MRZ": encode_mrz,
}
SAMPLE_TYPES: Mapping[str, type] = dict.fromkeys(ENCODERS, MultibeamSample)


def soundings_geographic(d: KmallDatagram) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                                                      npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """(lat deg, lon deg, depth below the waterline m, valid) of an #MRZ's soundings."""
    if d.kind != DgmType.MRZ or d.soundings is None:
        raise DecodeError(f"{d.kind} has no soundings")
    pi = d.parts["pingInfo"]
    s = d.soundings
    lat = pi["latitude_deg"] + s["deltaLatitude_deg"].astype(float)
    lon = pi["longitude_deg"] + s["deltaLongitude_deg"].astype(float)
    depth = s["z_reRefPoint_m"].astype(float) - pi["z_waterLevelReRefPoint_m"]
    valid = (s["detectionType"] == 0) & (s["detectionMethod"] != 0)
    return lat, lon, depth, valid
