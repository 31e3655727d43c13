"""Where a flight node's design comes from: a design file, the cache, or a child process.

The flight node is a flight computer: it flies a design computed beforehand and imports neither
the simulator (JSBSim) nor the design tools (python-control, SciPy). A design is an artefact
(``common.artefact``) keyed by the airframe's files, the stack's design code and the options:
``flightnode design --out FILE`` writes one (and always caches it); a node given ``--design FILE``
refuses a file whose key no longer matches (other airframe files, code or libraries, or other
options than it was asked for); a node without one takes the cached design of its options, or,
when there is none yet, has it computed and cached by a child process
(``flightnode design``), so that its own process never loads the simulator.
"""

from __future__ import annotations

import logging
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aircraft.registry import AirframeDescription
from common import artefact
from common.errors import InputError
from controller.stack import FlightStack

log = logging.getLogger(__name__)

KIND = "design"
_CHILD_TIMEOUT_S = 600.0


class DesignUnavailable(InputError):
    """The design could not be had: ``exit_code`` is what its computation exited with."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def design_key(airframe: AirframeDescription, stack: FlightStack, options: Any) -> str:
    return artefact.key(KIND, airframe.folder, stack.design_sources, options)


def cached_path(airframe: AirframeDescription, stack: FlightStack, options: Any) -> Path:
    return artefact.cache_path(KIND, airframe.name, design_key(airframe, stack, options))


def write_design(path: Path, airframe: AirframeDescription, stack: FlightStack, design: Any) -> None:
    options = stack.design_options_of(design)
    digest = design_key(airframe, stack, options)
    artefact.save(Path(path), design, artefact.meta_of(KIND, airframe.name, digest, options))


def _differences(have: Any, asked: dict[str, Any]) -> list[str]:
    return [f"{k} {getattr(have, k, None)!r} (asked {v!r})" for k, v in asked.items()
            if v is not None and getattr(have, k, None) != v]


def read_design(path: Path, airframe: AirframeDescription, stack: FlightStack,
                asked: dict[str, Any] | None = None) -> Any:
    """The design in ``path``, refused unless it is a design of ``airframe`` from these files and
    this code, with the options ``asked`` (those not None)."""
    design, meta = artefact.load(Path(path), stack.design_types)
    if meta.get("kind") != KIND or meta.get("airframe") != airframe.name:
        raise artefact.ArtefactError(f"{path} is not a design of the {airframe.name} (it is a "
                                     f"{meta.get('kind')} of {meta.get('airframe')!r})")
    options = artefact.options_from_json(meta["options"], stack.design_types)
    expected = design_key(airframe, stack, options)
    if meta.get("key") != expected:
        raise artefact.ArtefactError(
            f"{path} was made from other airframe files, design code or libraries than these "
            f"(key {str(meta.get('key'))[:12]}…, now {expected[:12]}…): write it again with "
            f"flightnode design --airframe {airframe.name} --out {path}")
    wrong = _differences(options, asked or {})
    if wrong:
        raise artefact.ArtefactError(f"{path} is another design than the one asked: " + ", ".join(wrong))
    if not stack.design_matches(airframe, design):
        raise artefact.ArtefactError(f"{path} holds a design of another {airframe.name} airframe")
    return design


def obtain_design(airframe: AirframeDescription, stack: FlightStack, options: Any, *,
                  compute_here: bool, say: Callable[[str], None] | None = None) -> Any:
    """The design of ``options``: from the cache, else computed (in this process if
    ``compute_here``, else by a child process) and cached."""
    path = cached_path(airframe, stack, options)
    if path.is_file():
        try:
            design = read_design(path, airframe, stack)
        except artefact.ArtefactError:
            pass  # unreadable or from an older format: computed again below
        else:
            if say is not None:
                say(f"design from the cache ({path})")
            return design
    if compute_here:
        if say is not None:
            say("computing the design (trim, linearisation, gains)")
        design = stack.build_design(airframe, options)
        try:
            write_design(path, airframe, stack, design)
        except OSError as exc:  # a read-only cache: the design is still good, only not kept
            log.warning("cannot cache the design in %s: %s", path.parent, exc)
        return design
    if say is not None:
        say(f"no cached design for these options: computing it in a child process (cached in "
            f"{path.parent})")
    argv, path = design_child(airframe, stack, options)
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          timeout=_CHILD_TIMEOUT_S)
    if done.returncode != 0:
        raise DesignUnavailable(f"the design could not be computed: {child_failure(done.stderr, done.returncode)}",
                                done.returncode)
    return read_design(path, airframe, stack)


def design_child(airframe: AirframeDescription, stack: FlightStack, options: Any) -> tuple[list[str], Path]:
    """The command that computes the design of ``options`` in a child process (the flight node
    and its ground-station link never load the simulator), and the cache file it writes."""
    path = cached_path(airframe, stack, options)
    return ([sys.executable, "-m", "flightnode.cli", "design", "--airframe", airframe.name,
             "--options-json", artefact.canonical(options), "--out", str(path)], path)


def child_failure(stderr: str, exit_code: int) -> str:
    """What a design child that failed said, in one line."""
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    cause = lines[-1] if lines else f"exit code {exit_code}"
    return cause.removeprefix("flightnode design: error: ")
