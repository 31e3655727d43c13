"""Parameters as a ground station sees them: names, PX4's two types, byte-wise values, a file.

PX4 has only INT32 and REAL32 parameters (MAVLink devguide ``en/services/parameter.md``), and
QGroundControl decodes every PARAM_VALUE byte-wise (``mavlink_param_union_t``: the float field
holds the integer's four bytes), whatever the capability bits say (QGC
``src/FactSystem/ParameterManager.cc``); MAVSDK does the same for any autopilot but ArduPilot.
So an INT32 goes on the wire as the float whose bytes are the integer's (3 is 4.2e-45), and a
PARAM_SET of an INT32 is read the same way.

A :class:`ParamSpec` says what one parameter is; a :class:`ParamTable` holds the specs in a
fixed order (a parameter's index is its place: a ground station loads by index and a count that
must not change) and their values, and persists the values that differ from the defaults to a
JSON file, written atomically, read back at start (a value the file holds that is no longer
valid is dropped with a warning, so a stale file cannot stop a node from starting).
"""

from __future__ import annotations

import json
import logging
import math
import os
import struct
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from controller.gcs.px4 import PARAM_TYPE_INT32, PARAM_TYPE_REAL32

log = logging.getLogger(__name__)

MAX_NAME_CHARS = 16
_INT32 = struct.Struct("<i")
_FLOAT = struct.Struct("<f")

#: what a parameter change does
DESIGN = "design"     # the law and observer are designed again (a child process), then switched
LIVE = "live"         # applied to the flying law at once
MODE = "mode"         # the commander's (failsafes, sticks)
SYSTEM = "system"     # read-only facts of this vehicle


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``kind`` "int" (INT32) or "float" (REAL32); ``minimum``/``maximum`` bound
    what a ground station may set (inclusive); ``choices`` name the values of an enumeration
    (then only those are accepted); ``group`` says what a change does (module constants)."""

    name: str
    kind: str
    default: float
    minimum: float
    maximum: float
    unit: str
    description: str
    group: str
    choices: Mapping[int, str] = field(default_factory=lambda: MappingProxyType({}))
    read_only: bool = False

    def __post_init__(self) -> None:
        if not (0 < len(self.name) <= MAX_NAME_CHARS and self.name.isascii()
                and self.name.replace("_", "").isalnum()):
            raise ValueError(f"parameter name {self.name!r}: 1..16 ASCII letters, digits or _")
        if self.kind not in ("int", "float"):
            raise ValueError(f"parameter {self.name}: kind int or float, got {self.kind!r}")
        if self.group not in (DESIGN, LIVE, MODE, SYSTEM):
            raise ValueError(f"parameter {self.name}: unknown group {self.group!r}")
        if not self.minimum <= self.default <= self.maximum:
            raise ValueError(f"parameter {self.name}: default {self.default} outside "
                             f"[{self.minimum}, {self.maximum}]")
        object.__setattr__(self, "choices", MappingProxyType(dict(self.choices)))

    @property
    def mav_type(self) -> int:
        return PARAM_TYPE_INT32 if self.kind == "int" else PARAM_TYPE_REAL32

    def check(self, value: float) -> str | None:
        """Why ``value`` cannot be this parameter's (None: it can)."""
        if self.read_only:
            return f"{self.name} is read-only"
        if not math.isfinite(value):
            return f"{self.name} = {value} is not a finite number"
        if self.kind == "int" and value != int(value):
            return f"{self.name} is an integer, got {value}"
        if self.choices and int(value) not in self.choices:
            return (f"{self.name} = {value:g}: one of "
                    + ", ".join(f"{k} {v}" for k, v in self.choices.items()))
        if not self.minimum <= value <= self.maximum:
            return f"{self.name} = {value:g} outside [{self.minimum:g}, {self.maximum:g}] {self.unit}".rstrip()
        return None

    def normalise(self, value: float) -> float:
        """The value as the parameter holds it: an int for INT32; a float as itself (a default
        or a design's value keeps its double: rounding it to the wire's REAL32 would make every
        design another one than the command line's)."""
        if self.kind == "int":
            return int(value)
        return float(value)

    def same(self, a: float, b: float) -> bool:
        """Whether two values are the same on the wire (a REAL32's float32)."""
        if self.kind == "int":
            return int(a) == int(b)
        return _as_float32(a) == _as_float32(b)

    def from_wire(self, value: float) -> float:
        """A value set over the wire: the default itself when it is the default's REAL32 (so a
        ground station that sets back the default gets the default design, not a neighbour)."""
        if self.kind == "float" and self.same(value, self.default):
            return float(self.default)
        return self.normalise(value)


def _as_float32(value: float) -> float:
    try:
        return _FLOAT.unpack(_FLOAT.pack(value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)


def encode_value(spec: ParamSpec, value: float) -> float:
    """The float a PARAM_VALUE carries: an INT32 byte-wise, a REAL32 as itself."""
    if spec.kind == "int":
        return _FLOAT.unpack(_INT32.pack(int(value)))[0]
    return float(value)


def decode_value(spec: ParamSpec, wire: float, wire_type: int) -> float:
    """The value a PARAM_SET asks for: byte-wise for an INT32-typed set (what QGC, MAVSDK and
    MAVProxy send to a PX4 autopilot), the float itself for a REAL32-typed one (an integer
    parameter set with a REAL32 type is read as the number it says)."""
    if wire_type == PARAM_TYPE_REAL32 or spec.kind == "float" and wire_type != PARAM_TYPE_INT32:
        return float(wire)
    return float(_INT32.unpack(_FLOAT.pack(wire))[0])


def name_of(param_id: bytes | str) -> str:
    """A PARAM_* message's param_id as text: 16 bytes, NUL-terminated only when shorter."""
    if isinstance(param_id, bytes):
        param_id = param_id.split(b"\0", 1)[0].decode("ascii", errors="replace")
    return param_id.split("\0", 1)[0]


class ParamTable:
    """The vehicle's parameters in a fixed order, their values, and their file."""

    def __init__(self, specs: Iterable[ParamSpec], path: Path | None = None) -> None:
        self.specs: tuple[ParamSpec, ...] = tuple(specs)
        names = [s.name for s in self.specs]
        if len(set(names)) != len(names):
            raise ValueError(f"parameter names repeat: {sorted(n for n in names if names.count(n) > 1)}")
        self._index = {s.name: i for i, s in enumerate(self.specs)}
        self._values: dict[str, float] = {s.name: s.normalise(s.default) for s in self.specs}
        self.path = path
        if path is not None:
            self._load(path)

    def __len__(self) -> int:
        return len(self.specs)

    def index(self, name: str) -> int | None:
        return self._index.get(name)

    def spec(self, name: str) -> ParamSpec | None:
        i = self._index.get(name)
        return None if i is None else self.specs[i]

    def value(self, name: str) -> float:
        return self._values[name]

    @property
    def values(self) -> Mapping[str, float]:
        return MappingProxyType(self._values)

    def set(self, name: str, value: float) -> None:
        """Set a checked value (the caller checked it with ``spec.check``)."""
        spec = self.spec(name)
        if spec is None:
            raise KeyError(name)
        self._values[name] = spec.normalise(value)

    def force(self, name: str, value: float) -> None:
        """Set a read-only fact (the vehicle's own, e.g. its system id), not persisted."""
        self._values[name] = self.spec(name).normalise(value)

    def changed(self) -> dict[str, float]:
        """The values that differ from their defaults (what the file holds)."""
        return {s.name: self._values[s.name] for s in self.specs
                if not s.read_only and self._values[s.name] != s.normalise(s.default)}

    def save(self) -> None:
        """Write the changed values to the file, atomically (a reader never sees half of it)."""
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"parameters": self.changed()}, indent=1, sort_keys=True)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=self.path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text + "\n")
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def _load(self, path: Path) -> None:
        if not path.is_file():
            return
        try:
            saved = json.loads(path.read_text()).get("parameters", {})
            if not isinstance(saved, dict):
                raise ValueError("'parameters' is not an object")
        except (OSError, ValueError, AttributeError) as exc:
            log.warning("parameters: %s is unreadable (%s): the defaults are used", path, exc)
            return
        for name, value in saved.items():
            spec = self.spec(name)
            why = "unknown parameter" if spec is None else (
                spec.check(value) if isinstance(value, (int, float)) else "not a number")
            if why is not None:
                log.warning("parameters: %s: %s = %r dropped (%s)", path, name, value, why)
                continue
            self._values[name] = spec.normalise(value)

    def load_values(self, values: Mapping[str, float]) -> None:
        """Values from elsewhere (another process's table), each checked."""
        for name, value in values.items():
            spec = self.spec(name)
            if spec is not None and (spec.read_only or spec.check(value) is None):
                self._values[name] = spec.normalise(value)


def index_of(table: Mapping[int, str], value: str) -> int:
    """The integer a choice parameter's ``table`` gives ``value``."""
    return next(k for k, v in table.items() if v == value)
