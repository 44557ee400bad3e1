"""A block's worth of samples from one sensor, kept as columns and turned into objects on demand.

Building a frozen dataclass costs one to several microseconds in CPython; a glider with a full
suite produces about 16 samples per simulated second, which alone would cap a run near 50,000x real
time. So sensors compute every value for all the due instants with numpy and hand back a
:class:`SampleBatch`: the columns plus a factory. Indexing or iterating builds the sample objects
(cached, so each is built once); a consumer that only counts, slices by time or writes columns
never pays for them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Generic, TypeVar, overload

import numpy as np
import numpy.typing as npt

__all__ = ["SampleBatch", "slot_builder"]

T = TypeVar("T")


def slot_builder(cls: type[T]) -> Callable[..., T]:
    """A fast constructor of a frozen slots dataclass: values of its first fields in order, defaults after.

    Sets the slots through their member descriptors, skipping the generated ``__init__``'s per-field
    ``object.__setattr__`` calls (about 40 % cheaper for the 28-field DVL sample). Only for plain
    sample dataclasses: no ``__post_init__``, no validation.
    """
    fs = dataclasses.fields(cls)  # type: ignore[arg-type]
    if getattr(cls, "__post_init__", None) is not None:
        raise TypeError(f"slot_builder: {cls.__name__} has a __post_init__")
    setters = [getattr(cls, f.name).__set__ for f in fs]
    # per field: (value, factory); a field with neither must be given a value
    defaults: list[tuple[Any, Callable[[], Any] | None]] = []
    for f in fs:
        factory = None if f.default_factory is dataclasses.MISSING else f.default_factory
        defaults.append((f.default, factory))
    new = object.__new__

    def build(*values: Any) -> T:
        o = new(cls)
        for setter, v in zip(setters, values, strict=False):
            setter(o, v)
        for k in range(len(values), len(setters)):
            value, factory = defaults[k]
            if factory is not None:
                value = factory()
            elif value is dataclasses.MISSING:
                raise TypeError(f"{cls.__name__}: no value for field {fs[k].name!r}")
            setters[k](o, value)
        return o

    return build


class SampleBatch(Sequence[T], Generic[T]):
    """Samples of one sensor on one vehicle, sorted by delivery time.

    ``t_ns``: measurement instants (the samples' ``t_ns``); ``deliver_ns``: when the world hands each
    one over (measurement time plus latency). ``columns`` are 1-D arrays (or lists) of one length;
    ``factory(*row)`` builds sample ``i`` from ``row = (columns[0][i], columns[1][i], ...)`` as Python
    scalars.
    """

    __slots__ = ("_built", "columns", "deliver_ns", "factory", "sensor", "t_ns", "vehicle")

    def __init__(  # noqa: PLR0917 (one batch's identity and columns)
        self,
        vehicle: str,
        sensor: str,
        t_ns: npt.NDArray[np.int64],
        deliver_ns: npt.NDArray[np.int64],
        columns: Sequence[Any],
        factory: Callable[..., T],
    ) -> None:
        self.vehicle = vehicle
        self.sensor = sensor
        self.t_ns = t_ns
        self.deliver_ns = deliver_ns
        self.columns = tuple(columns)
        self.factory = factory
        self._built: list[T] | None = None

    @classmethod
    def empty(cls, vehicle: str, sensor: str, factory: Callable[..., T], n_columns: int) -> SampleBatch[T]:
        """A batch with no samples."""
        z = np.zeros(0, dtype=np.int64)
        return cls(vehicle, sensor, z, z, [np.zeros(0)] * n_columns, factory)

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    def materialise(self) -> list[T]:
        """Every sample as an object (built once, then cached)."""
        if self._built is None:
            cols = [c.tolist() if isinstance(c, np.ndarray) else list(c) for c in self.columns]
            f = self.factory
            self._built = [f(*row) for row in zip(*cols, strict=True)] if cols else []
        return self._built

    @overload
    def __getitem__(self, i: int) -> T: ...

    @overload
    def __getitem__(self, i: slice) -> list[T]: ...

    def __getitem__(self, i: int | slice) -> T | list[T]:
        return self.materialise()[i]

    def __iter__(self) -> Iterator[T]:
        return iter(self.materialise())

    def take(self, index: npt.NDArray[Any] | slice) -> SampleBatch[T]:
        """A batch of the samples selected by an index, a boolean mask or a slice (views, no copy)."""
        cols = [c[index] if isinstance(c, np.ndarray) else np.asarray(c, dtype=object)[index] for c in self.columns]
        return SampleBatch(self.vehicle, self.sensor, self.t_ns[index], self.deliver_ns[index], cols, self.factory)

    def concat(self, other: SampleBatch[T]) -> SampleBatch[T]:
        """This batch followed by ``other`` (same sensor), re-sorted by delivery time."""
        if len(other) == 0:
            return self
        if len(self) == 0:
            return other
        pairs = zip(self.columns, other.columns, strict=True)
        cols = [np.concatenate([np.asarray(a), np.asarray(b)]) for a, b in pairs]
        t = np.concatenate([self.t_ns, other.t_ns])
        d = np.concatenate([self.deliver_ns, other.deliver_ns])
        out = SampleBatch(self.vehicle, self.sensor, t, d, cols, self.factory)
        if np.any(np.diff(d) < 0):
            out = out.take(np.argsort(d, kind="stable"))
        return out

    def split(self, t_end_ns: int) -> tuple[SampleBatch[T], SampleBatch[T]]:
        """(delivered at or before ``t_end_ns``, delivered later)."""
        k = int(np.searchsorted(self.deliver_ns, t_end_ns, side="right"))
        if k == len(self):
            return self, self.take(slice(0, 0))
        return self.take(slice(0, k)), self.take(slice(k, None))

    def __repr__(self) -> str:
        return f"SampleBatch({self.vehicle!r}, {self.sensor!r}, n={len(self)})"
