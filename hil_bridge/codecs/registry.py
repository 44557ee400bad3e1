"""The one registry of codecs: protocol name (``nmea0183``, ``rdi_pd0``, ``pa500`` ...) to its codec.

Every codec module follows the contract written down in ``hil_bridge/codecs/CONTRACT.md``: either
module-level ``PROTOCOL``, ``Options``, ``options_from_dict``, ``ENCODERS``, ``SAMPLE_TYPES``,
``make_parser``, ``decode`` (and ``answer`` for polled instruments), or a ``PROTOCOLS`` mapping of
names to namespaces holding the same attributes (a module with several devices, e.g. ``altimeters``).
The registry flattens both shapes into :class:`Codec` records so that profiles pick a protocol by
name without special cases.

Modules are imported on first use, not when this module is imported, so that the CLI stays quick and a
codec module that fails to import is reported by name instead of breaking every other codec.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from hil_bridge.codecs.base import PushParser
from hil_bridge.errors import ConfigError

__all__ = ["CODEC_MODULES", "Codec", "CodecRegistry", "default_registry"]

CODEC_MODULES: tuple[str, ...] = (
    "hil_bridge.codecs.nmea0183",
    "hil_bridge.codecs.rdi_pd0",
    "hil_bridge.codecs.rdi_pd45",
    "hil_bridge.codecs.rdi_ascii",
    "hil_bridge.codecs.dvl_waterlinked",
    "hil_bridge.codecs.dvl_nortek",
    "hil_bridge.codecs.altimeters",
    "hil_bridge.codecs.pressure",
    "hil_bridge.codecs.usbl",
    "hil_bridge.codecs.nmea2000",
    "hil_bridge.codecs.kmall",  # issue 13: Kongsberg KMALL multibeam datagrams
)
"""The modules the default registry loads, in this order (a missing module is simply absent)."""

Encoder = Callable[[Any, Any], bytes]


def _generic_options_from_dict(options_cls: type) -> Callable[[Mapping[str, Any], str], Any]:
    """A fallback ``options_from_dict`` for a namespace that defines only a dataclass ``Options``."""

    def from_dict(d: Mapping[str, Any], source: str) -> Any:
        names = {f.name for f in dataclasses.fields(options_cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"{source}: options.{unknown[0]}: expected one of {', '.join(sorted(names))}")
        try:
            return options_cls(**d)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: options: {exc}") from exc

    return from_dict


@dataclass(frozen=True)
class Codec:
    """One protocol's codec, whatever shape its module has."""

    name: str
    module: str
    options_cls: type
    options_from_dict: Callable[[Mapping[str, Any], str], Any]
    encoders: Mapping[str, Encoder]
    sample_types: Mapping[str, type]
    make_parser: Callable[..., PushParser[Any]]
    decode: Callable[..., Any]
    answer: Callable[[bytes, Any, Any], bytes | None] | None = None

    @property
    def messages(self) -> tuple[str, ...]:
        """The message names this codec can encode."""
        return tuple(self.encoders)

    @property
    def can_answer_polls(self) -> bool:
        return self.answer is not None

    def default_options(self) -> Any:
        """The codec's options with every default (``options_from_dict({})``)."""
        return self.options_from_dict({}, f"<{self.name} defaults>")

    def encoder(self, message: str) -> Encoder:
        """The encoder of ``message``; ConfigError listing the known messages otherwise."""
        try:
            return self.encoders[message]
        except KeyError:
            raise ConfigError(
                f"protocol {self.name!r} has no message {message!r}: known: {', '.join(self.encoders)}"
            ) from None

    @classmethod
    def from_namespace(cls, name: str, module: str, ns: Any) -> Codec:
        """Build from a module or a namespace following the codec contract (AttributeError if not)."""
        options_cls = ns.Options
        from_dict = getattr(ns, "options_from_dict", None) or _generic_options_from_dict(options_cls)
        return cls(
            name=name,
            module=module,
            options_cls=options_cls,
            options_from_dict=from_dict,
            encoders=dict(ns.ENCODERS),
            sample_types=dict(ns.SAMPLE_TYPES),
            make_parser=ns.make_parser,
            decode=ns.decode,
            answer=getattr(ns, "answer", None),
        )


@dataclass
class CodecRegistry:
    """Protocol name to :class:`Codec`, loaded from codec modules by their dotted names.

    ``broken`` records the modules that exist but failed to import or do not follow the contract
    (module name to the reason), so that a lookup error can say why a protocol is missing.
    """

    modules: Sequence[str] = CODEC_MODULES
    _codecs: dict[str, Codec] = field(default_factory=dict, init=False)
    broken: dict[str, str] = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        for modname in self.modules:
            self._load(modname)

    def _load(self, modname: str) -> None:
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                return  # not written (yet): the protocol is simply unknown
            self.broken[modname] = f"{type(exc).__name__}: {exc}"
            return
        except Exception as exc:  # a half-written module must not take every other codec down
            self.broken[modname] = f"{type(exc).__name__}: {exc}"
            return
        try:
            if hasattr(mod, "PROTOCOLS"):
                for name, ns in mod.PROTOCOLS.items():
                    self.register(Codec.from_namespace(name, modname, ns))
            elif hasattr(mod, "PROTOCOL"):
                self.register(Codec.from_namespace(mod.PROTOCOL, modname, mod))
            else:
                self.broken[modname] = "defines neither PROTOCOL nor PROTOCOLS"
        except AttributeError as exc:
            self.broken[modname] = f"does not follow the codec contract: {exc}"

    def register(self, codec: Codec) -> None:
        """Add a codec; a second codec with the same name is a programming error."""
        if codec.name in self._codecs:
            first = self._codecs[codec.name].module
            raise ValueError(f"protocol {codec.name!r} registered twice ({first}, {codec.module})")
        self._codecs[codec.name] = codec

    def get(self, name: str) -> Codec:
        """The codec of protocol ``name``; ConfigError listing the known names otherwise."""
        try:
            return self._codecs[name]
        except KeyError:
            known = ", ".join(sorted(self._codecs)) or "none"
            msg = f"unknown protocol {name!r}: known: {known}"
            if self.broken:
                msg += f" (not loaded: {', '.join(sorted(self.broken))})"
            raise ConfigError(msg) from None

    def names(self) -> list[str]:
        return sorted(self._codecs)

    def __contains__(self, name: object) -> bool:
        return name in self._codecs

    def __iter__(self) -> Iterator[Codec]:
        return iter([self._codecs[n] for n in sorted(self._codecs)])

    def __len__(self) -> int:
        return len(self._codecs)


@cache
def default_registry() -> CodecRegistry:
    """The registry of every codec module in :data:`CODEC_MODULES` (built once per process)."""
    return CodecRegistry()
