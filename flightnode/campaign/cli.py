"""``flightnode campaign FILE``: fly a campaign on Dask, or list its runs, or summarize its rows.

Exit codes: 0 every run has its row (whatever the flights' verdicts: they are the data), 2 a bad
campaign file or cluster (one line naming the cause), 3 stopped before the end (the scheduler
lost or stuck: started again, the campaign runs only what is missing), 130 Ctrl-C, 143 SIGTERM
(likewise: a campaign started in the background, where SIGINT is ignored, stops on ``kill``).
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
from pathlib import Path

from link.contract import EXIT_OK

EXIT_INTERRUPTED = 3
log = logging.getLogger(__name__)


class Terminated(BaseException):
    """SIGTERM: stop as for Ctrl-C (the rows in hand flushed, the local cluster closed); a
    BaseException, as KeyboardInterrupt is, so that no library's ``except Exception`` takes it."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated()


def make_designs(campaign, runs) -> None:
    """Every design the runs fly, made (or found in the cache) before the cluster starts: a
    design option the airframe refuses is said now, and workers on this machine find them made."""
    import json as _json

    from flightnode.campaign.runner import _design
    from flightnode.args import position_of
    from aircraft.registry import find_airframe
    airframe = find_airframe(campaign.airframe)
    scenarios = airframe.load_scenarios()
    seen = set()
    for run in runs:
        position = position_of(airframe, scenarios[run.params["scenario"]], None)
        k = (_json.dumps(run.params["design"], sort_keys=True), position)
        if k not in seen:
            seen.add(k)
            _design(airframe.name, k[0], position)


def cmd_campaign(args: argparse.Namespace) -> int:
    from flightnode.campaign.runner import code_version, replay_argv
    from flightnode.campaign.spec import load_campaign
    campaign = load_campaign(args.file)
    if args.all_artifacts:
        import dataclasses
        campaign = dataclasses.replace(campaign, artifacts="all")
    version = code_version()
    runs = campaign.runs(version)
    out = Path(args.out or Path("runs") / campaign.name)
    if args.dry_run:
        import shlex
        print(f"campaign {campaign.name}: {len(runs)} runs ({campaign.airframe}, {campaign.driver}; "
              f"code {version}; rows to {out})")
        for run in runs:
            print(f"{run.key}  {shlex.join(replay_argv(run.params))}")
        return EXIT_OK
    from flightnode.campaign import summary as summ
    from flightnode.campaign.store import Store
    if not args.summary:
        from flightnode.campaign.engine import ClusterOptions, run_campaign
        make_designs(campaign, runs)
        out.mkdir(parents=True, exist_ok=True)
        (out / "campaign.json").write_text(json.dumps(
            {"file": campaign.path, "name": campaign.name, "code_version": version, "runs": len(runs),
             "description": campaign.description}, indent=1))
        options = ClusterOptions(scheduler=args.scheduler, scheduler_file=args.scheduler_file,
                                 workers=args.workers)
        previous = signal.signal(signal.SIGTERM, _terminate)
        try:
            outcome = run_campaign(campaign, runs, out, options, stall_s=args.stall,
                                   retry_errors=args.retry_errors, flush_rows=args.flush_rows)
        except (KeyboardInterrupt, Terminated) as exc:
            print(f"flightnode campaign: stopped; the rows so far are in {out}: the same command "
                  "goes on with what is missing", file=sys.stderr)
            return 143 if isinstance(exc, Terminated) else 130
        finally:
            signal.signal(signal.SIGTERM, previous)
        if outcome.skipped:
            print(f"{outcome.skipped} of {outcome.total} runs already had their row in {out}", file=sys.stderr)
        if outcome.interrupted:
            print(f"flightnode campaign: stopped: {outcome.interrupted}; {outcome.ran} run(s) done this "
                  f"time, rows in {out}: the same command goes on with what is missing", file=sys.stderr)
            return EXIT_INTERRUPTED
    table = Store(out).table()
    if table is None:
        print(f"flightnode campaign: no rows in {out}", file=sys.stderr)
        return EXIT_OK
    import pyarrow as pa
    if args.summary:   # every row of this campaign on disk, whatever code version flew it
        mine = table.filter(pa.array([c == campaign.name for c in table["campaign"].to_pylist()]))
        versions = sorted(set(mine["code_version"].to_pylist()) - {None})
        if versions != [version]:
            print(f"rows of code version(s) {', '.join(versions)} (this code: {version})", file=sys.stderr)
    else:
        wanted = {r.key for r in runs}
        mine = table.filter(pa.array([k in wanted for k in table["key"].to_pylist()]))
    s = summ.summarize(campaign, mine)
    text = summ.text(s, total=len(runs))
    print(text)
    (out / "summary.md").write_text(summ.markdown(s, total=len(runs)))
    (out / "summary.json").write_text(json.dumps(s, indent=1, default=str))
    for p in summ.plots(campaign, mine, out):
        print(f"plot saved to {p}")
    print(f"rows: {out} (Parquet, {mine.num_rows} rows)")
    return EXIT_OK


def add_campaign(sub: argparse._SubParsersAction) -> None:
    from flightnode.args import positive_float, positive_int
    p = sub.add_parser("campaign", help="fly a campaign of runs (seeds, model errors, faults) on Dask")
    p.add_argument("file", metavar="FILE", help="the campaign file (TOML; campaigns/ has examples)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a Dask scheduler's address (tcp://HOST:PORT) instead of a local cluster")
    where.add_argument("--scheduler-file", default=None, metavar="PATH",
                       help="a Dask scheduler file (dask scheduler --scheduler-file, dask-jobqueue)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--out", default=None, metavar="DIR", help="where the rows go (default runs/NAME)")
    p.add_argument("--all-artifacts", action="store_true",
                   help="keep every run's CSV (and tlog), not only the failed runs'")
    p.add_argument("--dry-run", action="store_true", help="list the runs and their replay commands, fly none")
    p.add_argument("--summary", action="store_true", help="only summarize the rows already in DIR")
    p.add_argument("--retry-errors", action="store_true",
                   help="fly again the runs whose row is an error (a crash), replacing their rows")
    p.add_argument("--stall", type=positive_float, default=None, metavar="S",
                   help="stop when no run has finished for S seconds (default max(120, 10 x the "
                        "longest run so far))")
    # rows per part file at most (tests: every row on disk at once)
    p.add_argument("--flush-rows", type=positive_int, default=20, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_campaign)
