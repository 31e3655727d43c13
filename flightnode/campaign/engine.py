"""A campaign's runs on Dask: each run one task, each row on disk as soon as it is in.

The cluster is a ``distributed.LocalCluster`` of worker processes (one thread each: a flight
holds the GIL, and JSBSim is not shared between threads), or the scheduler a user names (its
address or its scheduler file: a ``dask scheduler`` with ``dask worker``s, or the scheduler of a
dask-jobqueue or dask-kubernetes cluster). Before any run, the workers and the scheduler prove
they can import flightnode at the campaign's code version (a probe task): a worker that cannot
would leave its tasks pending for ever, a scheduler that cannot would fail them all.

What is never lost, and how (Dask executes a task at least once; a run has exactly one row):

* a run that raises: ``runner.run_one`` catches it and returns an error row;
* a worker that dies mid-run: the scheduler runs the task again elsewhere; a run that kills
  ``allowed-failures`` + 1 workers (a segfault) ends as ``KilledWorker``, an error row;
* each result is released as soon as its row is buffered, so a later worker death cannot make
  Dask recompute finished runs; rows go to disk in small atomic batches (``store``);
* a lost scheduler cancels every pending task: no row is written for them, the batch in hand is
  flushed and the campaign stops (exit 3); started again it runs only the keys without a row;
* a scheduler that hangs is never reported by Dask: a watchdog stops the campaign when no run
  has finished for ``stall_s``;
* Ctrl-C or SIGTERM: the workers ignore SIGINT (``quiet`` preload), the client flushes and exits
  130 (143).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import shlex
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from flightnode.campaign.runner import code_version, probe, replay_argv, run_one
from flightnode.campaign.spec import Campaign, CampaignError, Run
from flightnode.campaign.store import Store

log = logging.getLogger(__name__)

PRELOAD = "flightnode.campaign.quiet"


class Interrupted(RuntimeError):
    """The campaign stopped before every run had its row (the scheduler lost or stuck)."""


@dataclass(frozen=True)
class ClusterOptions:
    """Where the runs go: a scheduler's address or file, else a LocalCluster of ``workers``."""

    scheduler: str | None = None
    scheduler_file: str | None = None
    workers: int | None = None              # None: one per core
    connect_timeout_s: float = 10.0
    worker_memory: str = "2GiB"
    probe_timeout_s: float = 120.0


@contextlib.contextmanager
def open_client(options: ClusterOptions) -> Iterator[Any]:
    """A connected ``distributed.Client`` (and its LocalCluster, closed after)."""
    import dask
    from distributed import Client, LocalCluster
    dask.config.set({"distributed.comm.timeouts.connect": f"{options.connect_timeout_s:g}s"})
    # distributed sets its loggers to INFO: a connection, a worker, each said over the progress line
    if not log.isEnabledFor(logging.INFO):
        for name in ("distributed", "distributed.scheduler", "distributed.core", "distributed.nanny",
                     "distributed.worker", "distributed.client"):
            logging.getLogger(name).setLevel(logging.WARNING)
    if options.scheduler or options.scheduler_file:
        try:
            client = (Client(options.scheduler, timeout=options.connect_timeout_s) if options.scheduler
                      else Client(scheduler_file=options.scheduler_file, timeout=options.connect_timeout_s))
        except (OSError, TimeoutError) as exc:
            raise CampaignError(f"cannot reach the scheduler "
                                f"{options.scheduler or options.scheduler_file}: {exc}") from None
        with client:
            yield client
        return
    workers = options.workers or os.cpu_count() or 1
    # the workers ignore Ctrl-C (the client stops them); 127.0.0.1:0: no dashboard on 8787 for
    # all to see (None still opens one)
    with dask.config.set({"distributed.worker.preload": [PRELOAD]}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               memory_limit=options.worker_memory, dashboard_address="127.0.0.1:0",
                               silence_logs=logging.ERROR)
    with cluster, Client(cluster, timeout=options.connect_timeout_s) as client:
        yield client


def check_cluster(client: Any, options: ClusterOptions) -> int:
    """The number of worker threads, once the scheduler and every worker have shown they run the
    campaign's code version; CampaignError otherwise."""
    ours = code_version()
    try:
        client.wait_for_workers(1, timeout=options.probe_timeout_s)
    except (TimeoutError, OSError) as exc:
        raise CampaignError(f"no worker joined the scheduler within {options.probe_timeout_s:g} s: {exc}") from None
    try:
        answers = client.run(probe)
        # the scheduler unpickles the task graph too: a task proves it can
        task = client.submit(probe, pure=False).result(timeout=options.probe_timeout_s)
    except Exception as exc:
        raise CampaignError(f"the cluster cannot run flightnode ({type(exc).__name__}: {exc}): the "
                            "scheduler and every worker need it installed") from None
    wrong = {w: a["code_version"] for w, a in answers.items() if a["code_version"] != ours}
    if task["code_version"] != ours:
        wrong["a task"] = task["code_version"]
    if wrong:
        w, v = next(iter(wrong.items()))
        raise CampaignError(f"worker {w} runs flightnode {v}, this client {ours}: install the same "
                            "code on every worker")
    return sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())


class Progress:
    """The progress line on ``stream``: runs done, passed, failed, errors, rate, time left. On a
    terminal one line rewritten in place; elsewhere (a CI log) a line every ``every_s``."""

    def __init__(self, total: int, done: int, stream: TextIO = sys.stderr, every_s: float = 10.0,
                 passed: int = 0, failed: int = 0, errors: int = 0) -> None:
        """``done`` runs already have their row, of which ``passed``, ``failed`` and ``errors``."""
        self.total, self.done = total, done
        self.passed, self.failed, self.errors = passed, failed, errors
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.every_s = 0.5 if self.tty else every_s
        self._t0 = time.monotonic()
        self._session = 0
        self._gap_s: float | None = None   # seconds between runs, an average over the last ~50
        self._last_run = self._t0
        self._shown = 0.0

    def add(self, row: dict[str, Any]) -> None:
        now = time.monotonic()
        self.done += 1
        self._session += 1
        if row.get("error"):
            self.errors += 1
        elif row.get("passed"):
            self.passed += 1
        else:
            self.failed += 1
        if self._session >= 2:
            # an average of the gaps, not of their inverses: results come in bursts (two workers
            # finishing together), and a near-zero gap must not read as a huge rate
            gap = now - self._last_run
            self._gap_s = gap if self._gap_s is None else self._gap_s + (gap - self._gap_s) / min(self._session - 1, 50)
        self._last_run = now
        self.show()

    def line(self) -> str:
        elapsed = time.monotonic() - self._t0
        rate = (1.0 / self._gap_s if self._gap_s else
                (self._session / elapsed if elapsed > 0 and self._session else 0.0))
        left = self.total - self.done
        eta = f"{left / rate:.0f} s left" if rate > 0 and left else ("done" if not left else "-")
        return (f"{self.done}/{self.total} runs  {self.passed} passed  {self.failed} failed  "
                f"{self.errors} errors  {rate * 60:.0f}/min  {eta}")

    def show(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._shown < self.every_s:
            return
        self._shown = now
        if self.tty:
            self.stream.write("\r" + self.line().ljust(90))
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        self.show(force=True)
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def complete_row(row: dict[str, Any], run: Run, campaign: Campaign, out: Path) -> dict[str, Any]:
    """A worker's row with what the client adds: the campaign, the parameters as columns, the
    replay command, the artifacts written under ``out/artifacts``."""
    p = run.params
    wind = p.get("wind_ned_mps") or [None, None, None]
    row.update(
        key=run.key, campaign=campaign.name, airframe=p["airframe"], scenario=p["scenario"], seed=p["seed"],
        driver=p["driver"] if p.get("speed") is None else f"{p['driver']} x{p['speed']:g}",
        turbulence=p.get("turbulence"), wind_north_mps=wind[0], wind_east_mps=wind[1], wind_down_mps=wind[2],
        **{f"accel_bias_{a}_mps2": v for a, v in zip("xyz", p["accel_bias_mps2"])},
        **{f"gyro_bias_{a}_radps": v for a, v in zip("xyz", p["gyro_bias_radps"])},
        thrust_error=p["thrust_error"], mass_error=p["mass_error"], inertia_error=p["inertia_error"],
        lag_error=p["lag_error"], fault=";".join(p["faults"]), design=json.dumps(p["design"], sort_keys=True),
        params_json=json.dumps(p, sort_keys=True), replay=shlex.join(replay_argv(p)))
    kept = []
    for field, suffix in (("artifact_csv_gz", ".csv.gz"), ("artifact_tlog_gz", ".tlog.gz")):
        data = row.pop(field, None)
        if data:
            folder = out / "artifacts"
            folder.mkdir(parents=True, exist_ok=True)
            name = f"{p['scenario']}-seed{p['seed']}-{run.key}{suffix}"
            tmp = folder / f".{name}.tmp"
            tmp.write_bytes(data)
            os.replace(tmp, folder / name)   # a run done twice writes the same file twice
            kept.append(f"artifacts/{name}")
    row["artifacts"] = ";".join(kept) or None
    return row


def _error_row(run: Run, exc: BaseException) -> dict[str, Any]:
    from distributed import KilledWorker
    if isinstance(exc, KilledWorker):
        why = (f"KilledWorker: the run killed every worker it ran on ({exc}); a crash of the "
               "simulator or the memory limit")
    else:
        why = f"{type(exc).__name__}: {exc}"
    return {"key": run.key, "passed": False, "survived": False, "error": why, "wall_s": math.nan,
            "code_version": code_version()}


@dataclass
class Outcome:
    total: int
    skipped: int
    ran: int
    interrupted: str | None = None


def run_campaign(campaign: Campaign, runs: list[Run], out: Path, options: ClusterOptions,
                 progress_stream: TextIO = sys.stderr, stall_s: float | None = None,
                 retry_errors: bool = False, flush_rows: int = 20, flush_s: float = 5.0,
                 client: Any = None) -> Outcome:
    """Fly every run of ``runs`` that has no row in ``out`` yet (module docstring)."""
    store = Store(out)
    on_disk = store.verdicts()
    if retry_errors:
        again = {k for k, v in on_disk.items() if v == "error"}
        if again:
            store.drop_keys(again)
            on_disk = {k: v for k, v in on_disk.items() if k not in again}
    todo = [r for r in runs if r.key not in on_disk]
    before = Counter(on_disk[r.key] for r in runs if r.key in on_disk)
    outcome = Outcome(total=len(runs), skipped=len(runs) - len(todo), ran=0)
    if not todo:
        return outcome
    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(open_client(options))
        threads = check_cluster(client, options)
        progress = Progress(len(runs), outcome.skipped, progress_stream, passed=before["passed"],
                            failed=before["failed"], errors=before["error"])
        _loop(client, campaign, todo, out, store, progress, outcome, threads, stall_s, flush_rows, flush_s)
    return outcome


def _loop(client: Any, campaign: Campaign, todo: list[Run], out: Path, store: Store,
          progress: Progress, outcome: Outcome, threads: int, stall_s: float | None,
          flush_rows: int, flush_s: float) -> None:
    from distributed import as_completed
    version = code_version()
    runs = iter(todo)
    pending: dict[str, Run] = {}
    ac = as_completed()
    # a bounded window: a few tasks queued per thread, so a cluster that loses its scheduler has
    # little in flight, and the client holds no future it has no use for yet
    window = 2 * max(threads, 1) + 2

    def submit() -> None:
        run = next(runs, None)
        if run is not None:
            fut = client.submit(run_one, run.params, run.key, version, campaign.artifacts,
                                key=f"run-{run.key}", pure=False)
            pending[fut.key] = run
            ac.add(fut)

    for _ in range(window):
        submit()
    buffer: list[dict[str, Any]] = []
    seen: set[str] = set()
    last_flush = last_result = time.monotonic()
    longest_s = 0.0
    try:
        while pending:
            batch = ac.next_batch(block=False)
            now = time.monotonic()
            if not batch:
                limit = stall_s if stall_s is not None else max(120.0, 10.0 * longest_s)
                if now - last_result > limit:
                    raise Interrupted(f"no run finished for {limit:.0f} s: the scheduler or every "
                                      "worker is stuck")
                if buffer and now - last_flush > flush_s:
                    store.write(buffer)
                    buffer, last_flush = [], now
                progress.show()
                time.sleep(0.05)
                continue
            last_result = now
            for fut in batch:
                run = pending.pop(fut.key)
                if fut.status == "cancelled":   # the scheduler is gone: no row, stop
                    raise Interrupted(f"run {run.label} was cancelled: the scheduler was lost")
                if fut.status == "finished":
                    try:
                        row = fut.result(timeout=max(60.0, 10.0 * longest_s))
                    except Exception as exc:   # lost while gathered: as for the scheduler's loss
                        raise Interrupted(f"the result of {run.label} could not be fetched: {exc}") from None
                else:
                    row = _error_row(run, fut.exception())
                fut.release()   # its result no longer pinned on a worker that may die
                if run.key in seen:
                    continue
                seen.add(run.key)
                longest_s = max(longest_s, row.get("wall_s") or 0.0)
                buffer.append(complete_row(row, run, campaign, out))
                outcome.ran += 1
                progress.add(row)
                submit()
            if len(buffer) >= flush_rows or (buffer and now - last_flush > flush_s):
                store.write(buffer)
                buffer, last_flush = [], now
    except Interrupted as exc:
        outcome.interrupted = str(exc)
    finally:
        store.write(buffer)   # what is in hand is kept, whatever stops the loop
        progress.close()
        for fut in list(ac.futures):
            fut.release()
