"""An airframe's flight stack: what the generic node, harness, fly driver and command line need.

An airframe's registration names its stack (``AirframeDescription.stack``); the stack builds its
design (at design time, from the airframe's model), its estimators and laws (at run time, from
the design alone: the flight node imports no simulator), follows its scenarios' reference
schedules, and says what its logs hold and how its flights are judged. Design-time and analysis
code (synthesis, claims, plots) is imported only when called, so that the flight node starts
with numpy and the stack's run-time pieces.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any, NamedTuple

from pathlib import Path

from aircraft.registry import AirframeDescription
from aircraft.scenario import Scenario
from common.errors import InputError
from controller.flight_controller import FlightController, ShadowObserver


class Telemetry(NamedTuple):
    """What a ground station is shown of an estimate: attitude (``psi_rad`` None when the
    estimator has no heading: the node then shows the course over ground), body rates, and the
    airspeed (a multirotor's: its estimated speed relative to the air it cannot tell from the
    ground's, in still air the same)."""

    phi_rad: float
    theta_rad: float
    psi_rad: float | None
    p_radps: float
    q_radps: float
    r_radps: float
    airspeed_mps: float


class FlightStack(ABC):
    """The flight software of one kind of airframe (see the module docstring).

    Attributes a stack defines:

    * ``estimators``: the estimator kinds, the default first; ``laws``: the laws, likewise;
    * ``design_sources``: the modules and packages whose source makes a design (with the
      airframe's files and the options, the key of its cached artefact);
    * ``design_types``: the dataclasses a design artefact may hold;
    * ``log_columns``: the columns of a flight's log (``fly --csv``), each SI and absolute;
    * ``log_from_plant``: for a log column taken from the plant's record, the record's name of
      it when it is not the same (a MAVLink flight's log merges the two processes' records);
    * ``node_record_columns``: the columns of the flight node's per-tick record;
    * ``sweeps``: scenarios that are series of in-process flights, name -> description;
    * ``sensors``: what besides the IMU its estimators read (a subset of
      ``controller.flight_controller.AIDING_SENSORS``; empty: the IMU alone, and no aiding is
      sampled, decoded or passed);
    * ``comparison``: what ``flightnode compare`` flies side by side, label -> (law, pitot
      fitted), the first the reference, over ``comparison_scenarios``;
    * ``envelope_claims``: the beginnings of the names of its claims that say the aircraft
      stayed in its envelope (a flight that fails others but holds these and ends in the
      documented failsafe survived its fault).

    A law's own parameters, its tuning and the comparison of laws are optional (``law_report``,
    ``tune``, ``compare``): a stack without them refuses the commands in one line.
    """

    estimators: tuple[str, ...] = ()
    laws: tuple[str, ...] = ()
    design_sources: tuple[str, ...] = ()
    design_types: tuple[type, ...] = ()
    log_columns: tuple[str, ...] = ()
    log_from_plant: Mapping[str, str] = MappingProxyType({})
    node_record_columns: tuple[str, ...] = ()
    sweeps: Mapping[str, str] = MappingProxyType({})
    sensors: frozenset[str] = frozenset()
    comparison: Mapping[str, tuple[str, bool]] = MappingProxyType({})
    comparison_scenarios: tuple[str, ...] = ()
    envelope_claims: tuple[str, ...] = ("completed and finite",)

    # --- design ---------------------------------------------------------------------------------
    @abstractmethod
    def design_options(self, method: str | None = None, airspeed_mps: float | None = None,
                       min_real_part: float | None = None, position: str | None = None) -> Any:
        """The design options of the command line's choices (None: the default); ``position``
        is the flight's position source (``aircraft.scenario.POSITION_SOURCES``), which a
        design whose estimators read none ignores. A choice the airframe's design does not have
        raises InputError."""

    @abstractmethod
    def build_design(self, airframe: AirframeDescription, options: Any) -> Any:
        """The design from the airframe's model (design time: may import the simulator)."""

    @abstractmethod
    def design_options_of(self, design: Any) -> Any:
        """The options a design was made with."""

    @abstractmethod
    def design_label(self, design: Any) -> str:
        """What a flight's report says its design is (its ``design`` key)."""

    @abstractmethod
    def design_matches(self, airframe: AirframeDescription, design: Any) -> bool:
        """Whether ``design`` was made for this airframe."""

    @abstractmethod
    def design_report(self, design: Any) -> dict:
        """What ``flightnode design --json`` prints."""

    @abstractmethod
    def design_text(self, report: dict) -> str:
        """What ``flightnode design`` prints."""

    @abstractmethod
    def trim_report(self, airframe: AirframeDescription, airspeed_mps: float | None) -> dict:
        """What ``flightnode trim --json`` prints (design time); ``airspeed_mps`` None: the
        airframe's own trim condition."""

    @abstractmethod
    def trim_text(self, report: dict) -> str:
        """What ``flightnode trim`` prints."""

    # --- run time -------------------------------------------------------------------------------
    @abstractmethod
    def imu_rate_hz(self, design: Any) -> float:
        """The IMU rate the design is discrete at."""

    @abstractmethod
    def world_choices(self, design: Any) -> dict[str, Any]:
        """The world its flights need for ``design``, as ``sitl.world.WorldOptions`` fields (the
        wing's trim airspeed, a multirotor's position source): the in-process world is made with
        them, the plant process is given them on its command line."""

    @abstractmethod
    def start_point(self, design: Any) -> Any:
        """The starting point of the plant that the design was made at (the in-process world
        starts there, where the plant process finds its own)."""

    @abstractmethod
    def controller(self, design: Any, estimator: str | None = None,
                   law: str | None = None) -> FlightController:
        """The flight controller of an estimator kind and a law (None: the defaults)."""

    def law_for(self, scenario: Scenario | None, law: str | None) -> str:
        """The law a flight of ``scenario`` (None: no scenario, the hold reference) is flown
        with: ``law`` when asked, else the scenario's, else the stack's default; InputError for a
        law the stack does not have (or, in a stack that overrides this, one the scenario's
        references do not suit)."""
        chosen = law or (scenario.law if scenario is not None else None) or self.laws[0]
        if chosen not in self.laws:
            raise InputError(f"law {chosen!r}: one of {', '.join(self.laws)}")
        return chosen

    def monitor(self, design: Any) -> Any:
        """The airframe's monitor of its own flight (``controller.health``: what its estimates
        and commands show of a fault, and the reaction), or None."""
        return None

    def supervised(self, controller: FlightController, design: Any) -> FlightController:
        """``controller`` with the IMU's checks and the airframe's monitor attached
        (``controller.health``), as both drivers fly it."""
        from controller.health import ImuHealth
        controller.supervise(ImuHealth(self.imu_rate_hz(design)), self.monitor(design))
        return controller

    @abstractmethod
    def telemetry(self, estimate: Any) -> Telemetry:
        """What the node shows a ground station (and its status line) of an estimate."""

    @abstractmethod
    def shadow(self, design: Any, estimator: str) -> ShadowObserver | None:
        """Another estimator to run in shadow beside ``estimator``, or None."""

    @abstractmethod
    def schedule(self, design: Any, scenario: Scenario) -> Callable[[float], Any]:
        """The scenario's reference at a simulated time, as the law takes it."""

    @abstractmethod
    def node_record_row(self, sensor: Any, reference: Any, estimate: Any, shadow: Any,
                        command: Any, engaged: bool, used: bool) -> tuple:
        """One row of ``node_record_columns``: a HIL_SENSOR answered, what was flown."""

    @abstractmethod
    def log_row(self, t_s: float, reference: Any, truth: Any, estimate: Any, shadow: Any,
                command: Any, accel: Sequence[float], gyro: Sequence[float]) -> tuple:
        """One row of ``log_columns`` in an in-process flight."""

    # --- analysis -------------------------------------------------------------------------------
    @abstractmethod
    def evaluate(self, log: Any, design: Any) -> dict:
        """A flight's metrics and claims (``passed`` when every claim held)."""

    @abstractmethod
    def summary(self, report: dict) -> str:
        """The text of a flight's report."""

    @abstractmethod
    def plot(self, log: Any, path: str) -> None:
        """The figures of a flight, as a PNG."""

    @abstractmethod
    def run_sweep(self, name: str, design: Any, fly: Callable[..., Any], seed: int,
                  estimator: str) -> dict:
        """The report of one of ``sweeps``, its flights flown by ``fly(scenario, **run_options)``
        (the in-process harness's, with the options of ``flightnode.harness.RunOptions``)."""

    @abstractmethod
    def sweep_summary(self, report: dict) -> str:
        """The text of a sweep's report."""

    @abstractmethod
    def sweep_plot(self, report: dict, path: str) -> None:
        """The figure of a sweep, as a PNG."""

    # --- optional: a law's parameters, its tuning, the comparison of laws -----------------------
    def law_report(self, design: Any, law: str) -> dict:
        """What ``flightnode design --law LAW --json`` prints of a law that is not the design's."""
        raise InputError(f"law {law!r}: this airframe's laws have no parameters of their own")

    def law_text(self, report: dict) -> str:
        raise InputError("this airframe's laws have no parameters of their own")

    def tune(self, design: Any, law: str, fly: Callable[[Sequence[str], str, int], list[dict]]) -> dict:
        """The tuning record of ``law``, its flights flown by ``fly(laws, scenario, seed)``
        (in process, each law's ``evaluate`` report, in order)."""
        raise InputError(f"law {law!r} is not tuned by flights")

    def tuning_text(self, record: dict) -> str:
        raise InputError("no tuning to print")

    def write_tuning(self, design: Any, law: str, record: dict, command: str) -> Path:
        """Keep the tuning record where the law reads it; its path."""
        raise InputError(f"law {law!r} is not tuned by flights")

    def compare(self, reports: Mapping[str, Mapping[str, Sequence[dict]]]) -> dict:
        """The comparison of ``reports[label][scenario]`` (one ``evaluate`` report per seed)."""
        raise InputError("this airframe's stack has no comparison of laws")

    def comparison_text(self, summary: dict, markdown: bool = False) -> str:
        raise InputError("this airframe's stack has no comparison of laws")

    # --- the ground station ---------------------------------------------------------------------
    def gcs_profile(self, law: str | None = None) -> Any:
        """The airframe's side of the ground-station link (a ``controller.gcs.profile.GcsProfile``:
        its modes, parameters, sticks and failsafe; docs/gcs.md) for a flight of ``law`` (None:
        the default), or None: then its node has no ground-station link (it says so) and flies
        its command line's options."""
        return None
