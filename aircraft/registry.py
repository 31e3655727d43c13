"""Airframes by name: each is a folder with its JSBSim model, its data and one registration.

An airframe folder ``<name>/`` holds ``<name>.xml`` (the JSBSim aircraft), the data it needs,
and ``airframe.py``, which defines ``AIRFRAME = AirframeDescription(...)``: its actuator
channels (the MAVLink channel map), its MAV_TYPE, its physical parameter set, and, by import
path (``"module:attribute"``, resolved only when used), its JSBSim plant class, its scenarios and
its flight stack (design, estimators, laws, log columns, claims). Nothing else names an
airframe: the SITL, the link, the node loop, the harness and the command line take it from here.

Discovery reads the file system and imports nothing: the folders of this package that hold an
``airframe.py``, then each folder listed in ``$FLIGHTNODE_AIRFRAME_PATH`` (``os.pathsep``
separated) that holds one, or whose sub-folders do. The environment variable reaches child
processes, so a user's airframe outside the package flies in the SITL's two processes too.
Only :func:`find_airframe` executes a registration (and the modules it imports).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from common.errors import InputError
from aircraft.scenario import POSITION_SOURCES
from link.channels import WireChannel
from link.contract import N_CONTROLS

PACKAGE_ROOT = Path(__file__).resolve().parent
REGISTRATION_FILE = "airframe.py"
PATH_VARIABLE = "FLIGHTNODE_AIRFRAME_PATH"


class AirframeError(InputError):
    """An airframe that does not exist, or whose registration or parameter file is malformed."""


@dataclass(frozen=True)
class Channel:
    """One actuator channel: its physical command and its slot in HIL_ACTUATOR_CONTROLS.

    On the wire ``controls[index] = physical / scale``, so the wire range is
    ``(min / scale, max / scale)``. ``name`` carries the unit (``voltage_v``); the plant's
    record names the applied command ``cmd_<name>``. ``throttle`` channels make the throttle a
    ground station shows (the mean of their wire values).
    """

    name: str
    unit: str
    index: int
    min: float
    max: float
    failsafe: float
    scale: float
    description: str = ""
    throttle: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.index < N_CONTROLS:
            raise AirframeError(f"channel {self.name}: index {self.index} outside 0..{N_CONTROLS - 1}")
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise AirframeError(f"channel {self.name}: scale must be a positive number, got {self.scale}")
        if not (math.isfinite(self.min) and math.isfinite(self.max) and self.min < self.max):
            raise AirframeError(f"channel {self.name}: range [{self.min}, {self.max}] is empty")
        if not self.min <= self.failsafe <= self.max:
            raise AirframeError(f"channel {self.name}: failsafe {self.failsafe} outside its range")

    @property
    def wire_range(self) -> tuple[float, float]:
        return self.min / self.scale, self.max / self.scale


@dataclass(frozen=True)
class AirframeDescription:
    """What flies and with what: an airframe's registration (see the module docstring).

    ``plant``, ``scenarios`` and ``stack`` are import paths ``"module:attribute"`` of, in turn,
    the :class:`aircraft.jsbsim_plant.JsbsimPlant` subclass the plant process flies, the mapping
    name -> :class:`aircraft.scenario.Scenario` (read by both processes: the plant takes its
    world part, the node its reference schedule), and the :class:`controller.stack.FlightStack`
    of the flight node. ``params`` is the physical parameter set the plant and the design read
    (for the wing, ``aircraft.wing.params.WingParams``). ``position_source`` is what its flights'
    worlds tell of its position unless another is asked (``aircraft.scenario.POSITION_SOURCES``:
    the wing flies outdoors with a GPS; an indoor multirotor with motion capture).
    """

    name: str
    folder: Path
    mav_type: int
    channels: tuple[Channel, ...]
    params: object
    plant: str
    scenarios: str
    stack: str
    description: str = ""
    position_source: str = "gps"

    def __post_init__(self) -> None:
        if self.position_source not in POSITION_SOURCES:
            raise AirframeError(f"airframe {self.name}: position source {self.position_source!r}, "
                                f"not one of {', '.join(POSITION_SOURCES)}")
        indices = [c.index for c in self.channels]
        if not self.channels or len(set(indices)) != len(indices):
            raise AirframeError(f"airframe {self.name}: channels need distinct indices, got {indices}")
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise AirframeError(f"airframe {self.name}: channel names repeat: {names}")
        for what in ("plant", "scenarios", "stack"):
            if ":" not in getattr(self, what):
                raise AirframeError(f"airframe {self.name}: {what} must be 'module:attribute'")

    @property
    def wire_channels(self) -> list[WireChannel]:
        """The channels as the link maps them (``link.channels``)."""
        return [WireChannel(c.index, c.scale, *c.wire_range) for c in self.channels]

    @property
    def failsafe(self) -> tuple[float, ...]:
        """The actuators of a disarmed or abandoned aircraft, in channel order."""
        return tuple(c.failsafe for c in self.channels)

    def load_plant(self) -> type:
        return resolve(self.plant)

    def load_scenarios(self) -> dict:
        return resolve(self.scenarios)

    def load_stack(self):
        return resolve(self.stack)


def resolve(path: str) -> object:
    """The object an import path ``"module:attribute"`` names (the module imported now)."""
    module, _, attribute = path.partition(":")
    try:
        return getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError) as exc:
        raise AirframeError(f"cannot load {path}: {exc}") from exc


def _search_path() -> list[Path]:
    return [Path(p) for p in os.environ.get(PATH_VARIABLE, "").split(os.pathsep) if p]


def airframe_folders() -> dict[str, Path]:
    """name -> folder of every airframe found (package first, then $FLIGHTNODE_AIRFRAME_PATH).

    Raises AirframeError when two different folders register the same name."""
    found: dict[str, Path] = {}
    candidates = sorted(p for p in PACKAGE_ROOT.iterdir() if p.is_dir())
    for entry in _search_path():
        if (entry / REGISTRATION_FILE).is_file():
            candidates.append(entry)
        elif entry.is_dir():
            candidates += sorted(p for p in entry.iterdir() if p.is_dir())
    for folder in candidates:
        if not (folder / REGISTRATION_FILE).is_file():
            continue
        folder = folder.resolve()
        other = found.setdefault(folder.name, folder)
        if other != folder:
            raise AirframeError(f"airframe {folder.name!r} is registered twice: {other} and {folder}")
    return found


def known_airframes() -> list[str]:
    return sorted(airframe_folders())


def _registration_module(name: str, folder: Path) -> ModuleType:
    """The package's airframes are its modules; another folder's registration is executed
    afresh at each call (under a name of its own folder), so it reads its files as they are."""
    if folder.parent == PACKAGE_ROOT:
        return importlib.import_module(f"{__package__}.{name}.airframe")
    module_name = f"flightnode_airframe_{name}_{hashlib.sha1(str(folder).encode()).hexdigest()[:12]}"
    spec = importlib.util.spec_from_file_location(module_name, folder / REGISTRATION_FILE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module   # during its execution, as an import would
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[module_name]
        if isinstance(exc, AirframeError):
            raise
        raise AirframeError(f"{folder / REGISTRATION_FILE}: {exc}") from exc
    return module


def find_airframe(name: str) -> AirframeDescription:
    """The registration of airframe ``name``; AirframeError naming the known ones otherwise."""
    folders = airframe_folders()
    if name not in folders:
        known = ", ".join(sorted(folders)) or "none"
        raise AirframeError(f"unknown airframe {name!r} (known: {known})")
    module = _registration_module(name, folders[name])
    description = getattr(module, "AIRFRAME", None)
    if not isinstance(description, AirframeDescription):
        raise AirframeError(f"{folders[name] / REGISTRATION_FILE} defines no AIRFRAME = AirframeDescription(...)")
    if description.name != name or description.folder.resolve() != folders[name]:
        raise AirframeError(f"{folders[name] / REGISTRATION_FILE} registers {description.name!r} "
                            f"at {description.folder}, not {name!r} at {folders[name]}")
    return description
