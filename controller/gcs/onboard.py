"""The flight node's side of its ground-station link, which ``controller.node`` calls through a
few hooks (the node's loop is otherwise the one it always was).

* At start, :func:`design_with_parameters`: the design and the estimator of the persisted
  parameters, the command line's explicit choices (``--design``, ``--method``, ``--airspeed``,
  ``--observer``) over them; persisted design values whose design cannot be had or fails its
  check give way to the command line's design.
* :class:`Onboard` then checks that its ports can be bound and its key read (an InputError
  before anything flies), starts the link's process (``bridge``) and, at each poll, sends the
  node's :class:`~controller.gcs.messages.Snapshot` and applies what the link says: a
  :class:`~controller.gcs.messages.Directive` (what to fly: the node's ``_override`` is then
  the command of the sticks or of the disarmed failsafe actuators, or None for the law), live
  parameters, and a new design, read and built by a thread while the loop flies and swapped in
  by the node at the next tick boundary (:meth:`Onboard.switch`).
"""

from __future__ import annotations

import dataclasses
import logging
import socket
import sys
import threading
from pathlib import Path
from typing import Any, Callable

from common import artefact
from common.errors import InputError
from controller.design_store import cached_path, obtain_design, read_design, write_design
from controller.gcs.bridge import (
    GcsBridge, default_bind_ports, default_endpoints, read_signing_key, state_dir,
)
from controller.gcs.commander import vehicle_parameters
from controller.gcs.link import parse_gcs_endpoint
from controller.gcs.messages import (
    DesignRefused, DesignSwitched, Directive, LinkConfig, LiveParams, Snapshot, SwitchDesign,
)
from controller.gcs.params import ParamTable

log = logging.getLogger(__name__)

#: the interpreter's switch interval while a design is built: the longest the loop then waits
#: for the interpreter's lock
BUILD_SWITCH_INTERVAL_S = 0.0005


def design_with_parameters(airframe: Any, stack: Any, profile: Any, options: Any,
                           design_of_options: Callable[[], Any], say: Callable[[str], None] | None
                           ) -> tuple[Any, str | None, ParamTable, Path | None]:
    """(design, estimator, parameter table, mission file) of a node with a ground-station
    link (module docstring); ``design_of_options()`` gives the command line's design."""
    path = None
    if options.state_dir != "none":
        folder = Path(options.state_dir) if options.state_dir else state_dir()
        path = folder / f"{airframe.name}-{options.instance}" / "parameters.json"
    params = ParamTable(vehicle_parameters(profile), path)
    mission_path = None if path is None else path.with_name("mission.json")
    if options.observer is not None:
        params.load_values(profile.estimator_value(options.observer))
    observer = profile.estimator(params.values) or options.observer
    base = stack.design_options(method=options.method, airspeed_mps=options.airspeed_mps,
                                position=options.position or airframe.position_source)
    if options.design is None:
        try:
            wanted = profile.design_options(base, dict(params.values))
            # the command line's explicit choices win over the persisted ones
            if options.method is not None:
                wanted = dataclasses.replace(wanted, method=options.method)
            if options.airspeed_mps is not None:
                wanted = dataclasses.replace(wanted, airspeed_mps=options.airspeed_mps)
            if wanted != base:
                design = obtain_design(airframe, stack, wanted, compute_here=False, say=say)
                why = profile.check_design(design, observer)
                if why is None:
                    params.load_values(profile.design_values(design))
                    return design, observer, params, mission_path
                log.warning("node: the persisted design parameters give a design that fails its "
                            "check (%s): the command line's design flies", why)
        except InputError as exc:
            log.warning("node: the persisted design parameters give no design (%s): the command "
                        "line's design flies", exc)
    design = design_of_options()
    params.load_values(profile.design_values(design))
    return design, observer, params, mission_path


class Onboard:
    """The node's end of the link (module docstring). ``node`` is the FlightNode it serves:
    it reads its state and sets what it flies (its ``controller``, ``design``, ``mode``,
    ``armed``, ``failsafe``, ``_override``, ``_disarmed``, ``_schedule``)."""

    def __init__(self, node: Any, params: ParamTable, mission_path: Path | None) -> None:
        self.node = node
        self.profile = node.profile
        self.params = params
        self.mission_path = mission_path
        self.directive_seq = 0
        self.design_seq = 0
        self.ready: tuple | None = None      # (switch, design, controller, why): built, to swap in
        self._building = False
        self._switch_interval = sys.getswitchinterval()
        self._sticks = None
        self.bridge: GcsBridge | None = None
        self.profile.apply_live(node.design, node.controller, params.values)
        self.endpoints = self._endpoints()
        self._probe_ports()
        options = node.options
        self._signing_key = read_signing_key(options.signing_key) if options.signing_key else None

    # --- start and stop ----------------------------------------------------------------------
    def _endpoints(self) -> list[tuple[bool, str, int, str, int]]:
        """(listen, host, port, bind host, bind port) of each endpoint; PX4's local ports for
        the instance's own defaults, any free one for endpoints given."""
        opts = self.node.options
        binds = iter(default_bind_ports(opts.instance) if opts.gcs == default_endpoints(opts.instance) else ())
        out = []
        for text in opts.gcs:
            listen, host, port = parse_gcs_endpoint(text)
            out.append((listen, host, port, opts.gcs_bind, 0 if listen else next(binds, 0)))
        return out

    def _probe_ports(self) -> None:
        """InputError, before anything flies, when a ground-station port cannot be bound (most
        often another vehicle's: two sessions need --instance)."""
        for listen, host, port, bind_host, bind_port in self.endpoints:
            where = (host, port) if listen else (bind_host, bind_port)
            try:
                family, _, _, _, address = socket.getaddrinfo(*where, type=socket.SOCK_DGRAM)[0]
                with socket.socket(family, socket.SOCK_DGRAM) as probe:
                    probe.bind(address)
            except OSError as exc:
                hint = (" (another vehicle's? --instance N moves the ports, --gcs chooses them)"
                        if getattr(exc, "errno", None) == 98 else "")
                raise InputError(f"cannot bind the ground-station port {where[0]}:{where[1]}: "
                                 f"{exc.strerror or exc}{hint}") from None

    def start(self) -> None:
        self.bridge = GcsBridge(self._config())

    def close(self) -> None:
        if self.bridge is not None:
            self.bridge.close()

    def _config(self) -> LinkConfig:
        node = self.node
        opts, airframe, stack = node.options, node.airframe, node.stack
        design_path = Path(opts.design) if opts.design else cached_path(
            airframe, stack, stack.design_options_of(node.design))
        if not design_path.is_file():   # the link reads the design the node flies
            write_design(design_path, airframe, stack, node.design)
        return LinkConfig(
            airframe=airframe.name, system_id=node.system_id, instance=opts.instance,
            endpoints=tuple(self.endpoints), values=dict(self.params.values),
            param_path=str(self.params.path) if self.params.path else None,
            mission_path=str(self.mission_path) if self.mission_path else None,
            design_path=str(design_path),
            design_options_json=artefact.canonical(stack.design_options_of(node.design)),
            estimator=node.observer_kind, scenario=opts.scenario, signing_key=self._signing_key,
            tlog=_gcs_tlog(opts.tlog))

    # --- each poll ---------------------------------------------------------------------------
    def poll(self, now: float) -> None:
        """Tell the link the node's state, apply what it said; the link gone, :meth:`_ended`."""
        bridge = self.bridge
        if bridge is None or not bridge.alive:
            return
        for message in bridge.exchange(self._snapshot(now)):
            if isinstance(message, Directive):
                self._apply(message)
            elif isinstance(message, LiveParams):
                self.profile.apply_live(self.node.design, self.node.controller, message.values)
            elif isinstance(message, SwitchDesign):
                self._start_build(message)
        if not bridge.alive:
            self._ended()

    def _snapshot(self, now: float) -> Snapshot:
        node = self.node
        g = node.gps
        gps = None if g is None else (g.time_usec, g.fix_type, g.lat, g.lon, g.alt, g.eph, g.epv,
                                      g.vel, g.vn, g.ve, g.vd, g.cog, g.satellites_visible)
        ctl = node.controller
        return Snapshot(now, node.sim_time_s, node.samples, ctl.engaged, ctl.estimate,
                        ctl.reference, ctl.last_command, gps, self.directive_seq, self.design_seq,
                        ctl.rejected_samples, self.bridge.dropped, node.battery)

    def _apply(self, d: Directive) -> None:
        """Fly what the link's commander says (from the next IMU sample on)."""
        node = self.node
        ctl = node.controller
        was_law = node._override is None
        self.directive_seq = d.seq
        node.armed, node.failsafe = d.armed, d.failsafe
        if node.mode != d.mode and node._schedule is not None:
            node._schedule = None            # the scenario is left for good
            node._next_ref = None
            node.scenario_left_s = node.sim_time_s
        node.mode = d.mode
        node._disarmed = not d.armed
        if not d.armed:
            node._override = self._failsafe_command
        elif d.kind == "manual":
            self._sticks = d.sticks
            node._override = self._manual_command
        else:
            node._override = None
        if d.kind == "law" and d.reference is not None:
            ctl.set_reference(d.reference)
        if node._override is None and not was_law:
            self.profile.engage(node.design, ctl)   # the law takes the controls back

    def _manual_command(self, ctl: Any) -> Any:
        return self.profile.manual_command(self.node.design, ctl.estimate, self._sticks, self.params.values)

    def _failsafe_command(self, ctl: Any) -> Any:
        return self.profile.failsafe_command(self.node.design, ctl.estimate)

    def _ended(self) -> None:
        """The link process is gone: no ground station can fly the aircraft any more, so a mode
        a ground station drives gives way to the airframe's hold (its link-loss failsafe);
        disarmed stays disarmed, a scenario flies on."""
        node = self.node
        if node._schedule is not None or not node.armed:
            return
        ctl = node.controller
        current = None if node._override is not None else ctl.reference
        was_law = node._override is None
        node._override = None
        node.failsafe = "ground-station link ended"
        ctl.set_reference(self.profile.hold_reference(node.design, ctl.estimate, current))
        if not was_law:
            self.profile.engage(node.design, ctl)
        log.warning("node: the ground-station link ended: %s",
                    self.profile.describe_reference(ctl.reference))

    def restart_estimator(self) -> bool:
        """The estimator diverged (the aircraft left its envelope): disarmed or on the sticks,
        where the law does not fly, start it over (a fresh controller of the same design, in its
        warm-up: arming waits for it to converge again) and say True; else False (fatal)."""
        node = self.node
        if node._override is None:
            return False
        old = node.controller
        new = node.stack.supervised(node.stack.controller(node.design, node.observer_kind, node.law),
                                    node.design)
        new.events[:0] = old.events   # what the node said stays in its record
        node.controller = new
        new.set_reference(old.reference)
        new.last_command = old.last_command
        self.profile.apply_live(node.design, new, self.params.values)
        log.warning("node: the estimate diverged at t=%.3f s while %s: the estimator starts over",
                    node.sim_time_s, "disarmed" if node._disarmed else "on the sticks")
        return True

    # --- a new design ------------------------------------------------------------------------
    def _start_build(self, sw: SwitchDesign) -> None:
        if self._building:   # the link sends one at a time; a second is a fault there
            log.warning("node: a design switch while another is being built: ignored")
            return
        self._building = True
        # the thread shares the interpreter with the loop: hand the lock over often, so that
        # the loop waits at most half a millisecond for it while the design is built
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(BUILD_SWITCH_INTERVAL_S)
        threading.Thread(target=self._build, args=(sw,), name="design-build", daemon=True).start()

    def _build(self, sw: SwitchDesign) -> None:
        """The design thread: read and build the new controller (not the loop's time)."""
        node = self.node
        try:
            design = read_design(Path(sw.path), node.airframe, node.stack)
            ctl = node.stack.supervised(node.stack.controller(design, sw.estimator, node.law), design)
            self.ready = (sw, design, ctl, None)
        except Exception as exc:   # anything that stops the build refuses the switch
            self.ready = (sw, None, None, f"{type(exc).__name__}: {exc}")

    def switch(self) -> None:
        """At a tick boundary (after the flying controller's update): the new controller takes
        over, the actuators' step at the switch said to the link."""
        node = self.node
        sw, design, new, why = self.ready
        self.ready = None
        self._building = False
        sys.setswitchinterval(self._switch_interval)
        if why is not None:
            self.bridge.send(DesignRefused(sw.seq, why))
            return
        old = node.controller
        before = old.command_ahead
        self.profile.transfer(old, new)
        new.events[:0] = old.events   # what the node said stays in its record
        self.profile.apply_live(design, new, sw.values)
        after = new.command_ahead
        step: tuple[float, ...] = ()
        if before is not None and after is not None:
            step = tuple(a - b for a, b in zip(self.profile.actuators(after), self.profile.actuators(before)))
        node.controller, node.design, node.observer_kind = new, design, sw.estimator
        if node._schedule is not None:
            node._schedule = node.stack.schedule(design, node.scenario)
        self.design_seq = sw.seq
        self.bridge.send(DesignSwitched(sw.seq, node.sim_time_s, step))


def _gcs_tlog(tlog: str | None) -> str | None:
    """The ground-station link's own .tlog beside the node's: NAME.tlog -> NAME-gcs.tlog."""
    if tlog is None:
        return None
    p = Path(tlog)
    return str(p.with_name(p.stem + "-gcs" + (p.suffix or ".tlog")))
