"""A campaign's throughput: runs per minute on a local cluster of 1 worker and of N, side by side.

Each round flies every run of the campaign file once per cluster size, into a fresh directory,
the sizes in turns (which first alternates): a shared machine's load drifts over seconds, so the
figure to read is the median of the rounds' ratios, each from two measurements one right after
the other. The rate counts from the moment the cluster has shown it runs flightnode (its start,
the workers' spawn and imports, is ``start_s``) to the last row on disk.
"""

from __future__ import annotations

import io
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from flightnode.campaign.cli import make_designs
from flightnode.campaign.engine import ClusterOptions, check_cluster, open_client, run_campaign
from flightnode.campaign.runner import code_version
from flightnode.campaign.spec import load_campaign


def _warm(airframe_name: str) -> None:
    """A worker's imports of a flight, done before the clock starts (a campaign of thousands of
    runs pays them once per worker)."""
    import jsbsim  # noqa: F401
    from aircraft.registry import find_airframe
    from flightnode.harness import fly_inprocess  # noqa: F401
    find_airframe(airframe_name).load_stack()


def _once(campaign, runs, workers: int) -> dict[str, float]:
    options = ClusterOptions(workers=workers)
    with tempfile.TemporaryDirectory(prefix="flightnode-throughput-") as tmp:
        t0 = time.monotonic()
        with open_client(options) as client:
            check_cluster(client, options)
            client.run(_warm, campaign.airframe)
            t1 = time.monotonic()
            outcome = run_campaign(campaign, runs, Path(tmp), options, progress_stream=io.StringIO(),
                                   client=client)
            t2 = time.monotonic()
    if outcome.interrupted or outcome.ran != len(runs):
        raise RuntimeError(f"the throughput campaign stopped: {outcome.interrupted or outcome.ran} runs")
    return {"start_s": t1 - t0, "flying_s": t2 - t1, "runs_per_min": 60.0 * len(runs) / (t2 - t1)}


def measure(file: str | Path, sizes: tuple[int, int] = (1, 2), rounds: int = 3,
            progress: Callable[[str], None] = lambda text: None) -> dict:
    """Runs per minute of ``file``'s campaign on ``sizes[0]`` and ``sizes[1]`` workers, ``rounds``
    times each in turns; medians, and the median of the rounds' ratios (big over small)."""
    campaign = load_campaign(file)
    runs = campaign.runs(code_version())
    make_designs(campaign, runs)
    small, big = sizes
    measured: list[tuple[dict, dict]] = []
    for k in range(max(1, rounds)):
        order = (small, big) if k % 2 == 0 else (big, small)
        got = {n: _once(campaign, runs, n) for n in order}
        measured.append((got[small], got[big]))
        progress(f"round {k + 1}/{rounds}: {small} worker(s) {got[small]['runs_per_min']:.1f} runs/min, "
                 f"{big} worker(s) {got[big]['runs_per_min']:.1f} runs/min")
    return {
        "campaign": campaign.name, "runs": len(runs), "workers": [small, big],
        "runs_per_min": {str(small): statistics.median(m[0]["runs_per_min"] for m in measured),
                         str(big): statistics.median(m[1]["runs_per_min"] for m in measured)},
        "runs_per_min_rounds": {str(small): [m[0]["runs_per_min"] for m in measured],
                                str(big): [m[1]["runs_per_min"] for m in measured]},
        "ratio": statistics.median(m[1]["runs_per_min"] / m[0]["runs_per_min"] for m in measured),
        "ratio_rounds": [m[1]["runs_per_min"] / m[0]["runs_per_min"] for m in measured],
        "start_s": {str(small): statistics.median(m[0]["start_s"] for m in measured),
                    str(big): statistics.median(m[1]["start_s"] for m in measured)},
    }


def text(r: dict) -> str:
    small, big = (str(n) for n in r["workers"])
    def rounds(n: str) -> str:
        return ", ".join(f"{x:.1f}" for x in r["runs_per_min_rounds"][n])
    return "\n".join([
        f"campaign {r['campaign']} ({r['runs']} runs), local cluster, in turns, {len(r['ratio_rounds'])} round(s):",
        f"  {small} worker(s): {r['runs_per_min'][small]:.1f} runs/min (median of {rounds(small)}); "
        f"cluster start {r['start_s'][small]:.1f} s",
        f"  {big} worker(s): {r['runs_per_min'][big]:.1f} runs/min (median of {rounds(big)}); "
        f"cluster start {r['start_s'][big]:.1f} s",
        f"  ratio {big} / {small}: {r['ratio']:.2f} (median of the rounds' "
        + ", ".join(f"{x:.2f}" for x in r["ratio_rounds"]) + ")",
    ])
