"""Slocum ``.mi`` mission files and ``.ma`` mission-argument files, parsed as they are written in the field.

Grammar (Teledyne's, as the real files in ``shared/data/real/slocum`` use it; ``shared/specs/slocum.md``
s. 2 for glidersim's reading)::

    sensor: NAME(UNITS) VALUE          # initial value of a variable
    behavior: NAME                     # a new behaviour; later lines belong to it
        b_arg: NAME(UNITS) VALUE       # one argument (units in parentheses: (s), (sec), (X), ...)
        b_arg: args_from_file(enum) N  # read mafiles/<NAME[:6]><N as %02d>.ma

``#`` starts a comment anywhere on a line; tabs and spaces are both indentation; the last line may lack
its newline. A configuration file (``autoexec.mi``) also has ``name X`` and ``installed X`` lines.

An ``.ma`` file: ``behavior_name=NAME`` (any case) then ``<start:b_arg>`` ... ``<end:b_arg>`` and, for
goto_list, ``<start:waypoints>`` lines ``lon lat`` (DDMM.MMMM) ``<end:waypoints>``.

Precedence: a ``b_arg`` written in the ``.mi`` overrides the same argument in the ``.ma`` it names,
whatever the line order (as the issue and Teledyne's manuals have it; glidersim makes it depend on the
order, MIT's simulator the reverse: ``ma_wins=True``).

Errors are :class:`MissionError`, one line naming the file and line; a mission whose ``.ma`` files are
missing is refused with every missing file listed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from hil_bridge.errors import ConfigError

__all__ = ["Arg", "BehaviorSpec", "Mission", "MissionError", "ma_filename", "parse_ma", "parse_mission"]

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_ARG = re.compile(rf"(?P<name>{_NAME})\s*\(\s*(?P<unit>[^)]*)\)\s*(?P<value>\S+)$")
_BEHAVIOR = re.compile(rf"behavior\s*:\s*(?P<name>{_NAME})$", re.IGNORECASE)
_BARG = re.compile(r"b_arg\s*:\s*(?P<rest>.*)$", re.IGNORECASE)
_SENSOR = re.compile(r"sensor\s*:\s*(?P<rest>.*)$", re.IGNORECASE)
_CONFIG = re.compile(rf"(?P<key>name|installed)\s+(?P<value>{_NAME})$", re.IGNORECASE)
_BEHAVIOR_NAME = re.compile(rf"behavior_name\s*=\s*(?P<name>{_NAME})$", re.IGNORECASE)


class MissionError(ConfigError):
    """A mission or mission-argument file that cannot be flown (one line: file, line, what)."""


@dataclass(frozen=True, slots=True)
class Arg:
    """One argument value and where it was written (``file:line``)."""

    value: float
    unit: str
    where: str


@dataclass(frozen=True)
class BehaviorSpec:
    """One ``behavior:`` of a mission with its arguments merged from the ``.mi`` and its ``.ma``."""

    name: str
    """Lower case (``Goto_list`` and ``goto_list`` are the same behaviour)."""
    where: str
    args: dict[str, Arg] = field(default_factory=dict)
    waypoints: tuple[tuple[float, float], ...] = ()
    """From the ``.ma``: (x, y) = (lon, lat) in DDMM.MMMM, in file order."""
    ma_file: str | None = None

    def get(self, name: str, default: float) -> float:
        a = self.args.get(name)
        return default if a is None else a.value


@dataclass(frozen=True)
class Mission:
    """A parsed mission: its behaviours in file order (earliest = highest priority) and its sensor lines."""

    name: str
    path: Path
    behaviors: tuple[BehaviorSpec, ...]
    sensors: dict[str, Arg]
    config: tuple[tuple[str, str], ...] = ()
    """``name``/``installed`` lines of a configuration file (autoexec.mi)."""
    ma_files: tuple[Path, ...] = ()


def ma_filename(behavior: str, number: int) -> str:
    """The ``.ma`` a ``b_arg: args_from_file(enum) N`` names: first 6 letters of the behaviour + N as %02d."""
    return f"{behavior.lower()[:6]}{number:02d}.ma"


def _strip(raw: str) -> str:
    return raw.split("#", 1)[0].strip()


def _value(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise MissionError(f"{where}: expected a number, got {text!r}") from None


def _arg(rest: str, where: str, what: str) -> tuple[str, Arg]:
    m = _ARG.match(rest.strip())
    if m is None:
        raise MissionError(f"{where}: expected '{what}: name(units) value', got {rest.strip()!r}")
    return m.group("name"), Arg(_value(m.group("value"), where), m.group("unit").strip(), where)


def parse_ma(path: Path, behavior: str) -> tuple[dict[str, Arg], tuple[tuple[float, float], ...]]:
    """The b_args and waypoints of one ``.ma``; ``behavior`` is checked against its ``behavior_name``."""
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as exc:
        raise MissionError(f"{path}: cannot read ({exc.strerror})") from exc
    args: dict[str, Arg] = {}
    wpts: list[tuple[float, float]] = []
    block: str | None = None
    named = False
    for no, raw in enumerate(text.splitlines(), 1):
        where = f"{path}:{no}"
        line = _strip(raw)
        if not line:
            continue
        low = line.lower()
        if low in ("<start:b_arg>", "<start:waypoints>"):
            if block is not None:
                raise MissionError(f"{where}: {line} inside <start:{block}>")
            block = low[7:-1]
            continue
        if low in ("<end:b_arg>", "<end:waypoints>"):
            if block != low[5:-1]:
                raise MissionError(f"{where}: {line} without its <start:{low[5:-1]}>")
            block = None
            continue
        if not named:
            m = _BEHAVIOR_NAME.match(line)
            if m is None:
                raise MissionError(f"{where}: expected 'behavior_name={behavior}' first, got {line!r}")
            if m.group("name").lower() != behavior:
                raise MissionError(f"{where}: this .ma is for {m.group('name')!r}, not {behavior!r}")
            named = True
            continue
        if block == "b_arg":
            b = _BARG.match(line)
            if b is None:
                raise MissionError(f"{where}: expected 'b_arg: name(units) value', got {line!r}")
            k, a = _arg(b.group("rest"), where, "b_arg")
            args[k] = a
        elif block == "waypoints":
            parts = line.split()
            if len(parts) != 2:
                raise MissionError(f"{where}: expected a waypoint 'lon lat' (DDMM.MMMM), got {line!r}")
            wpts.append((_value(parts[0], where), _value(parts[1], where)))
        else:
            raise MissionError(f"{where}: {line!r} outside <start:b_arg> or <start:waypoints>")
    if block is not None:
        raise MissionError(f"{path}: <start:{block}> is never closed")
    if not named:
        raise MissionError(f"{path}: no behavior_name= line")
    return args, tuple(wpts)


def parse_mission(path: str | Path, mafiles: str | Path | None = None, *, ma_wins: bool = False) -> Mission:
    """Parse ``path`` (a ``.mi``) and every ``.ma`` it names, from ``mafiles`` (default: the glider's
    layout, ``../mafiles`` beside ``missions/``, else the mission's own folder)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="latin-1")
    except OSError as exc:
        raise MissionError(f"{p}: cannot read ({exc.strerror})") from exc
    if mafiles is None:
        up = p.parent.parent / "mafiles"
        ma_dir = up if up.is_dir() else p.parent
    else:
        ma_dir = Path(mafiles)
    sensors: dict[str, Arg] = {}
    config: list[tuple[str, str]] = []
    raw_behaviors: list[tuple[str, str, dict[str, Arg], int | None]] = []
    for no, raw in enumerate(text.splitlines(), 1):
        where = f"{p}:{no}"
        line = _strip(raw)
        if not line:
            continue
        if (m := _BEHAVIOR.match(line)) is not None:
            raw_behaviors.append((m.group("name").lower(), where, {}, None))
        elif (m := _BARG.match(line)) is not None:
            if not raw_behaviors:
                raise MissionError(f"{where}: b_arg before any behavior:")
            k, a = _arg(m.group("rest"), where, "b_arg")
            name, bwhere, args, n = raw_behaviors[-1]
            if k == "args_from_file":
                if a.value != int(a.value):
                    raise MissionError(f"{where}: args_from_file must be an integer, got {a.value}")
                raw_behaviors[-1] = (name, bwhere, args, int(a.value) if a.value >= 0 else None)
            else:
                args[k] = a
        elif (m := _SENSOR.match(line)) is not None:
            k, a = _arg(m.group("rest"), where, "sensor")
            sensors[k] = a
        elif (m := _CONFIG.match(line)) is not None:
            config.append((m.group("key").lower(), m.group("value")))
        else:
            raise MissionError(f"{where}: expected 'behavior:', 'b_arg:' or 'sensor:', got {line!r}")
    missing = [
        str(ma_dir / ma_filename(name, n))
        for name, _, _, n in raw_behaviors
        if n is not None and not (ma_dir / ma_filename(name, n)).is_file()
    ]
    if missing:
        raise MissionError(f"{p}: missing .ma file(s): {', '.join(missing)}")
    behaviors: list[BehaviorSpec] = []
    ma_files: list[Path] = []
    for name, where, mi_args, n in raw_behaviors:
        wpts: tuple[tuple[float, float], ...] = ()
        ma_name = None
        merged = dict(mi_args)
        if n is not None:
            ma_path = ma_dir / ma_filename(name, n)
            ma_args, wpts = parse_ma(ma_path, name)
            merged = {**mi_args, **ma_args} if ma_wins else {**ma_args, **mi_args}
            ma_name = ma_path.name
            ma_files.append(ma_path)
        behaviors.append(BehaviorSpec(name, where, merged, wpts, ma_name))
    return Mission(p.stem.lower(), p, tuple(behaviors), sensors, tuple(config), tuple(ma_files))
