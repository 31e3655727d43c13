"""In-process flights in parallel: what ``flightnode tune`` and ``flightnode compare`` fly.

Every flight is an in-process flight of the harness (the same world and flight controller as
over MAVLink), judged by the airframe's stack; a :class:`FlightPool` spreads them over worker
processes and gives the reports back in order. A later campaign runner may take this over.
"""

from __future__ import annotations

import logging
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Flight:
    """One in-process flight: a scenario, a law, a seed, a pitot fitted or not."""

    scenario: str
    law: str | None
    seed: int
    pitot: bool = False


def _fly_one(task: tuple[str, Any, Flight, bool]) -> dict:
    """What ``fly --json`` reports of one flight (``harness.flight_report``), with its seed and duration."""
    from aircraft.registry import find_airframe
    from flightnode.harness import RunOptions, flight_report, fly_inprocess
    name, design, flight, quiet = task
    if quiet:   # a flight that diverges says so in its report; hundreds of them need not log it
        logging.getLogger().setLevel(logging.ERROR)
    airframe = find_airframe(name)
    stack = airframe.load_stack()
    scenario = airframe.load_scenarios()[flight.scenario]
    log_ = fly_inprocess(airframe, design, scenario,
                         RunOptions(law=flight.law, seed=flight.seed, pitot=flight.pitot))
    report = flight_report(stack, design, log_, "in-process", flight.pitot)
    report.update(seed=flight.seed, duration_s=scenario.duration_s)
    return report


class FlightPool:
    """Processes that fly :class:`Flight` s of one airframe's design, in process, for as long as
    the pool lives (a context manager); one process: flown here.

    The workers are spawned (each imports what it needs afresh, no JSBSim state is forked), so a
    script that makes a pool must guard its top level with ``if __name__ == "__main__"``. A
    worker that dies ends the run with ``BrokenProcessPool`` rather than a wait for ever."""

    def __init__(self, airframe: Any, design: Any, jobs: int) -> None:
        self._name = airframe.name
        self._design = design
        self._quiet = not logging.getLogger().isEnabledFor(logging.INFO)
        self._pool = (ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"))
                      if jobs > 1 else None)

    def __enter__(self) -> FlightPool:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def fly(self, flights: Sequence[Flight], progress: Callable[[int, int], None] | None = None,
            each: Callable[[Flight, dict], None] | None = None) -> list[dict]:
        """The report of each flight, in order; ``each(flight, report)`` as each one comes."""
        # in a worker, silence the flights' warnings; here, leave the caller's logging alone
        quiet = self._quiet and self._pool is not None
        tasks = [(self._name, self._design, f, quiet) for f in flights]
        reports = self._pool.map(_fly_one, tasks) if self._pool is not None else map(_fly_one, tasks)
        out: list[dict] = []
        for flight, report in zip(flights, reports):
            out.append(report)
            if each is not None:
                each(flight, report)
            if progress is not None:
                progress(len(out), len(tasks))
        return out
