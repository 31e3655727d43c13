"""Campaigns on the real thing: the campaign file's checks, its runs and keys, the Parquet store,
and whole campaigns of real JSBSim flights on real Dask processes: a ``dask scheduler`` and
``dask worker``s started here, one worker killed mid-campaign and then the scheduler lost (every
run ends with one row, none twice, the second start flies only what is missing); a local
cluster stopped by Ctrl-C and resumed, a raising run as an error row, the summary, and a row's
replay command flying the same flight alone."""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from flightnode.campaign.runner import code_version, flatten, replay_argv
from flightnode.campaign.spec import CampaignError, load_campaign, parse_campaign, run_key
from flightnode.campaign.store import FIXED_NAMES, Store

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
       "DASK_LOGGING__DISTRIBUTED": "warning"}
WALL_CLOCK_KEYS = ("wall_time_s", "realtime_factor")


def _write(tmp: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp / name
    path.write_text(text)
    return path


# --- the campaign file --------------------------------------------------------------------------
BASE = 'airframe = "wing"\nscenarios = ["level"]\nseeds = [0, 1]\n'


@pytest.mark.parametrize("text, key", [
    ('airframe = "wing"\nseeds = [0]\n', "scenarios: missing"),
    (BASE + 'drivr = "mavlink"\n', "drivr: unknown key"),
    (BASE.replace('"level"', '"loop"'), "scenarios: 'loop' is not one of the wing's"),
    (BASE.replace('"wing"', '"blimp"'), "airframe: unknown airframe 'blimp'"),
    (BASE + 'driver = "ssh"\n', "driver: 'ssh': one of in-process, mavlink"),
    (BASE + "speed = 5\n", "speed: a free-running speed factor > 0, for the mavlink driver only"),
    (BASE.replace("[0, 1]", "[0, 0]"), "seeds: a seed is listed twice"),
    (BASE.replace("[0, 1]", "{ count = 0 }"), "seeds.count: 0: a whole number >= 1"),
    (BASE + "[sweep]\nturbulance = [\"light\"]\n", "sweep.turbulance: unknown axis"),
    (BASE + "[sweep]\nturbulence = [\"gale\"]\n", "sweep.turbulence: 'gale': one of none"),
    (BASE + "[sweep]\nthrust_error = []\n", "sweep.thrust_error: a non-empty list"),
    (BASE + "[sweep]\nmass_error = [-1.5]\n", "sweep.mass_error: -1.5: an error is above -1"),
    (BASE + '[sweep]\nfault = ["imu-stuck:gyro.q@3"]\n', "sweep.fault: fault imu-stuck"),
    (BASE + '[sweep]\nfault = ["link-loss=0.1@1+1"]\n', "fault: fault link-loss"),
    (BASE + '[sweep.design]\nlqr_gain = [1.0]\n', "sweep.design.lqr_gain: 'lqr_gain' is not one of the wing's design options"),
    (BASE + '[sweep.design]\nmethod = ["magic"]\n', "sweep.design.method: design options {'method': 'magic'}: design method 'magic'"),
    (BASE + "[sample]\nmass_error = { gauss = [0, 1] }\n", "sample.mass_error: one of"),
    (BASE + "[sample]\nmass_error = { uniform = [0.1, -0.1] }\n", "sample.mass_error: uniform"),
    (BASE + "[sweep]\nmass_error = [0.1]\n[sample]\nmass_error = { uniform = [0, 0.1] }\n",
     "sample.mass_error: swept and sampled both"),
    ('airframe = "quad"\nscenarios = ["quad-yz"]\nseeds = [0]\n[sweep]\nfault = ["elevon-stuck:left@2"]\n',
     "fault: fault elevon-stuck:left@2.0: the airframe has no left elevon"),
    (BASE + "metrics = [1]\n", "metrics: a list of report paths"),
    ("airframe = \nseeds", "not TOML"),
])
def test_a_bad_campaign_file_is_one_line_naming_the_key(tmp_path, text, key):
    path = _write(tmp_path, text)
    with pytest.raises(CampaignError) as info:
        load_campaign(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and key in message and "\n" not in message


def test_the_command_line_refuses_a_bad_file_with_exit_2_and_one_line(tmp_path):
    path = _write(tmp_path, BASE + "[sweep]\nturbulance = [\"light\"]\n")
    out = subprocess.run([sys.executable, "-m", "flightnode.cli", "campaign", str(path), "--dry-run"],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "sweep.turbulance" in out.stderr


def test_runs_their_keys_and_their_draws():
    text = {"airframe": "wing", "scenarios": ["level", "steps"], "seeds": {"count": 3, "first": 10},
            "sweep": {"accel_bias_x_mps2": [0.0, 0.1], "fault": ["", "imu-stuck:gyro.y@5"]},
            "sample": {"seed": 4, "mass_error": {"uniform": [-0.1, 0.1]}}}
    c = parse_campaign(text)
    runs = c.runs("v1")
    assert len(runs) == 2 * 2 * 2 * 3 and len({r.key for r in runs}) == len(runs)
    assert [r.params["seed"] for r in runs[:3]] == [10, 11, 12]
    assert runs[0].params["faults"] == [] and runs[3].params["faults"] == ["imu-stuck:gyro.y@5.0"]
    # a seed draws the same plant whatever the grid point, the scenario or the number of seeds
    by_seed = {}
    for r in runs:
        by_seed.setdefault(r.params["seed"], set()).add(r.params["mass_error"])
    assert all(len(v) == 1 for v in by_seed.values()) and len({v.pop() for v in by_seed.values()}) == 3
    fewer = parse_campaign({**text, "seeds": {"count": 1, "first": 11}}).runs("v1")
    assert fewer[0].params == next(r.params for r in runs if r.params["seed"] == 11)
    assert fewer[0].key == next(r.key for r in runs if r.params["seed"] == 11)
    # the key is the parameters' and the code version's
    assert run_key(runs[0].params, "v2") != runs[0].key
    assert replay_argv(runs[-1].params)[:8] == ["flightnode", "fly", "--airframe", "wing", "--scenario",
                                                "steps", "--seed", "12"]


def test_every_figure_of_a_report_has_a_column(tmp_path):
    """A row's keys are the store's fixed columns or flattened metrics, so none is dropped; a part
    missing a metric another has reads back as null there."""
    report = {"passed": True, "claims": [{"name": "alpha stays below the stall (rad)", "value": 0.1,
                                          "limit": 0.4, "ok": True, "relation": "<"}],
              "tracking_rms": {"u": 1.0}, "steps": [{"overshoot_pct": 2.0, "settled": True}], "design": "lqr"}
    flat = flatten(report)
    assert flat == {"m.passed": 1.0, "m.claim.alpha_stays_below_the_stall_rad": 0.1,
                    "m.claim.alpha_stays_below_the_stall_rad.ok": 1.0, "m.tracking_rms.u": 1.0,
                    "m.steps.0.overshoot_pct": 2.0, "m.steps.0.settled": 1.0, "m.claims_failed": 0.0}
    store = Store(tmp_path)
    store.write([{"key": "a", "passed": True, "error": None, **flat}])
    store.write([{"key": "b", "passed": False, "error": "ValueError: x"}, {"key": "a", "passed": False, "error": None}])
    (tmp_path / ".part-9.parquet.tmp").write_bytes(b"half a file")   # a writer killed mid-write
    t = store.table()
    assert t["key"].to_pylist() == ["a", "b"] and t["passed"].to_pylist() == [True, False]
    assert t["m.tracking_rms.u"].to_pylist() == [1.0, None]
    assert store.keys() == {"a": False, "b": True} and store.verdicts() == {"a": "passed", "b": "error"}
    assert store.drop_keys({"b"}) == 1 and set(store.keys()) == {"a"}
    assert all(k in FIXED_NAMES or k.startswith("m.") for k in
               ["key", "passed", "survived", "failsafe", "events", "report_json", "error", "wall_s",
                "code_version", "host", "pid", "started_unix_s", "sim_time_s", "traceback"])


# --- real Dask processes ------------------------------------------------------------------------
def _default_sigint() -> None:
    """In the child: SIGINT back to its default (a test run started in the background inherits it
    ignored, and Python then never turns it into KeyboardInterrupt)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _popen(argv: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(argv, cwd=ROOT, env=ENV, stdout=open(log, "ab"), stderr=subprocess.STDOUT,
                            start_new_session=True, preexec_fn=_default_sigint)


def _scheduler(tmp: Path, name: str) -> tuple[subprocess.Popen, str]:
    file = tmp / f"{name}.json"
    file.unlink(missing_ok=True)   # a killed scheduler leaves its file, pointing at a dead address
    proc = _popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                   "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(file)], tmp / f"{name}.log")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        with contextlib.suppress(FileNotFoundError, json.JSONDecodeError, KeyError):
            return proc, json.loads(file.read_text())["address"]   # written non-atomically: retried
        assert proc.poll() is None, (tmp / f"{name}.log").read_text()
        time.sleep(0.1)
    raise AssertionError(f"no scheduler file {file} within 60 s")


def _worker(tmp: Path, address: str, name: str) -> subprocess.Popen:
    return _popen([sys.executable, "-m", "dask", "worker", address, "--nthreads", "1", "--nworkers", "1",
                   "--name", name, "--death-timeout", "20", "--dashboard-address", "127.0.0.1:0",
                   "--memory-limit", "2GiB", "--local-directory", str(tmp / "dask"),
                   "--preload", "flightnode.campaign.quiet"], tmp / f"{name}.log")


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)


def _until(what: str, condition, timeout_s: float, proc: subprocess.Popen | None = None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the campaign ended (rc {proc.returncode}) before {what}")
        time.sleep(0.05)
    raise AssertionError(f"{what}: not within {timeout_s:g} s")


def _campaign(file: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "flightnode.cli", "campaign", str(file), "--out", str(out),
            "--flush-rows", "1", *extra]


LEVEL = 'airframe = "wing"\nscenarios = ["level"]\ndriver = "in-process"\n'


def test_a_worker_killed_and_the_scheduler_lost_mid_campaign_lose_no_run(tmp_path):
    """A real scheduler and two workers: worker w0's process is killed while it flies a run (its
    nanny starts another), then the scheduler is killed: the campaign stops with exit 3 and no
    row for what was cancelled; on a new scheduler and worker the same command flies only the
    runs without a row. In the end every run has exactly one row, none an error."""
    from distributed import Client
    file = _write(tmp_path, LEVEL + "seeds = { count = 16 }\n")
    out = tmp_path / "out"
    expected = {r.key for r in load_campaign(file).runs(code_version())}
    procs: list[subprocess.Popen] = []
    try:
        scheduler, address = _scheduler(tmp_path, "s1")
        procs += [scheduler, _worker(tmp_path, address, "w0"), _worker(tmp_path, address, "w1")]
        with Client(address, timeout=20) as client:
            client.wait_for_workers(2, timeout=120)
            w0 = next(a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "w0")
            victim_pid = client.run(os.getpid, workers=[w0])[w0]
            campaign = _popen(_campaign(file, out, "--scheduler", address), tmp_path / "campaign1.log")
            procs.append(campaign)
            busy = _until("w0 flying a run", lambda: [k for k in client.processing(workers=[w0]).get(w0, ())
                                                      if str(k).startswith("run-")], 180, campaign)
            os.kill(victim_pid, signal.SIGKILL)
            killed_key = str(busy[0])[len("run-"):]
        # the killed run, flown again on another worker, has its row; then the scheduler goes too
        _until("the killed run's row and 6 rows on disk",
               lambda: killed_key in (keys := Store(out).keys()) and len(keys) >= 6, 240, campaign)
        os.killpg(scheduler.pid, signal.SIGKILL)
        assert campaign.wait(timeout=120) == 3, (tmp_path / "campaign1.log").read_text()[-3000:]
        first = Store(out).keys()
        assert 6 <= len(first) < 16 and set(first) <= expected and killed_key in first
        assert "the scheduler was lost" in (tmp_path / "campaign1.log").read_text()
        _stop(procs)
        procs = []
        scheduler, address = _scheduler(tmp_path, "s2")
        procs += [scheduler, _worker(tmp_path, address, "w2"), _worker(tmp_path, address, "w3")]
        again = subprocess.run(_campaign(file, out, "--scheduler", address), cwd=ROOT, env=ENV,
                               capture_output=True, text=True, timeout=600)
        assert again.returncode == 0, again.stderr[-3000:]
        assert f"{len(first)} of 16 runs already had their row" in again.stderr
    finally:
        _stop(procs)
    table = Store(out).table()
    keys = [k for p in Store(out).parts() for k in pq.read_table(p, columns=["key"])["key"].to_pylist()]
    assert sorted(keys) == sorted(expected)   # on disk: each run once, not one twice
    assert table["error"].to_pylist() == [None] * 16 and all(table["passed"].to_pylist())


@pytest.fixture(scope="module")
def local_campaign(tmp_path_factory):
    """A campaign on a local cluster (one worker), stopped by SIGTERM after its first row, started
    again and stopped by Ctrl-C after one more, then started a third time: (campaign file, out dir,
    the keys after each stop, the stopped runs' logs, the last run). The runs that raise (at
    once) come first, so that flights are left to stop in."""
    tmp = tmp_path_factory.mktemp("local")
    file = _write(tmp, LEVEL + 'seeds = [0, 1, 2]\nmetrics = ["estimation.improved.u_rms_mps"]\n'
                  '[sweep]\nfault = ["imu-nan:accel.x@0+0.1", ""]\n'
                  '[sample]\nthrust_error = { uniform = [-0.05, 0.05] }\n')
    out = tmp / "out"
    stops, logs = [], []
    for k, (sig, rc) in enumerate(((signal.SIGTERM, 143), (signal.SIGINT, 130))):
        rows = len(stops[-1]) + 1 if stops else 1
        proc = _popen(_campaign(file, out, "--workers", "1", "--all-artifacts"), tmp / f"stop{k}.log")
        try:
            _until(f"{rows} row(s) on disk", lambda: len(Store(out).keys()) >= rows, 300, proc)
            proc.send_signal(sig)   # the client alone, as a terminal's Ctrl-C would with the workers
            assert proc.wait(timeout=120) == rc
        finally:
            _stop([proc])
        stops.append(set(Store(out).keys()))
        logs.append((tmp / f"stop{k}.log").read_text())
    again = subprocess.run(_campaign(file, out, "--workers", "1", "--all-artifacts"), cwd=ROOT, env=ENV,
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    return file, out, stops, logs, again


def test_stopped_by_sigterm_or_ctrl_c_it_goes_on_with_what_is_missing(local_campaign):
    file, out, stops, logs, again = local_campaign
    assert 1 <= len(stops[0]) < len(stops[1]) < 6 and stops[0] < stops[1]
    for log in logs:
        assert "stopped; the rows so far are in" in log
        assert "Traceback" not in log   # the workers ignore the Ctrl-C; the client stops them
    assert f"{len(stops[1])} of 6 runs already had their row" in again.stderr
    table = Store(out).table()
    assert table.num_rows == 6 and set(table["key"].to_pylist()) == {r.key for r in load_campaign(file).runs(code_version())}
    assert "6/6 runs  3 passed  0 failed  3 errors" in again.stderr   # the progress line, rows on disk counted


def test_a_run_that_raises_is_a_row_with_its_error(local_campaign):
    _, out, _, _, again = local_campaign
    rows = Store(out).table().to_pylist()
    errors = [r for r in rows if r["error"]]
    assert len(errors) == 3 and all(r["fault"] == "imu-nan:accel.x@0.0+0.1" for r in errors)
    assert all(r["error"] == "ValueError: first IMU sample is not usable (not finite)" for r in errors)
    assert all("Traceback" in r["traceback"] and not r["passed"] for r in errors)
    flown = [r for r in rows if not r["error"]]
    assert all(r["passed"] and r["survived"] and r["m.estimation.improved.u_rms_mps"] > 0 for r in flown)
    # the summary: every run counted, the error runs first among the worst, replayable
    assert "errors 3" in again.stdout and "worst runs" in again.stdout
    # per grid point (the fault, the sampled thrust error's bins): the file's metric, where reported
    points = [line.split() for line in again.stdout.split("per grid point:")[1].split("\n\n")[0].splitlines()[3:]]
    assert len(points) == 6 and sorted(p[1].startswith("fault=imu-nan") for p in points) == [False] * 3 + [True] * 3
    assert all((p[-2:] == ["not", "reported"]) == p[1].startswith("fault=imu-nan") for p in points)
    assert "| fault | imu-nan:accel.x@0.0+0.1 | 3 | 0 | 0.0 % | 0 | 0 | 3 |" in (out / "summary.md").read_text()
    assert all((out / name).stat().st_size > 1000 for name in ("pass_rate.png", "errors.png", "summary.json"))
    assert all((out / a).exists() for r in flown for a in r["artifacts"].split(";"))


def test_the_replay_command_flies_a_row_again(local_campaign):
    """A row's replay command, run alone, gives the row's report (its wall time aside)."""
    _, out, _, _, _ = local_campaign
    row = max((r for r in Store(out).table().to_pylist() if not r["error"]), key=lambda r: abs(r["thrust_error"]))
    argv = shlex.split(row["replay"])
    assert argv[:2] == ["flightnode", "fly"] and "--thrust-error" in argv
    replay = subprocess.run([sys.executable, "-m", "flightnode.cli", *argv[1:], "--json"], cwd=ROOT, env=ENV,
                            capture_output=True, text=True, timeout=300)
    got, want = json.loads(replay.stdout), json.loads(row["report_json"])
    for report in (got, want):
        for k in WALL_CLOCK_KEYS:
            report.pop(k)
    assert got == want


def test_over_mavlink_a_failed_run_keeps_its_csv_and_tlog(tmp_path):
    """The two-process driver on a local cluster: the run with a 0.1 m/s^2 accelerometer bias fails
    its steady-error claim and keeps its CSV and tlog; the passing run keeps none (the default)."""
    file = _write(tmp_path, 'airframe = "wing"\nscenarios = ["level"]\ndriver = "mavlink"\nseeds = [0]\n'
                  '[sweep]\naccel_bias_x_mps2 = [0.0, 0.1]\n')
    out = tmp_path / "out"
    done = subprocess.run(_campaign(file, out, "--workers", "1"), cwd=ROOT, env=ENV, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    rows = {r["accel_bias_x_mps2"]: r for r in Store(out).table().to_pylist()}
    assert rows[0.0]["passed"] and rows[0.0]["artifacts"] is None and rows[0.0]["error"] is None
    bad = rows[0.1]
    assert not bad["passed"] and bad["survived"] and json.loads(bad["report_json"])["transport"] == "mavlink"
    kept = bad["artifacts"].split(";")
    assert [Path(k).suffixes[-2:] for k in kept] == [[".csv", ".gz"], [".tlog", ".gz"]]
    import gzip
    csv = gzip.decompress((out / kept[0]).read_bytes()).decode().splitlines()
    assert csv[0].startswith("t_s,") and len(csv) == 1 + 20 * 250
    (tmp_path / "run.tlog").write_bytes(gzip.decompress((out / kept[1]).read_bytes()))
    from pymavlink import mavutil
    tlog = mavutil.mavlink_connection(str(tmp_path / "run.tlog"))
    types = set()
    while (m := tlog.recv_match()) is not None:
        types.add(m.get_type())
    assert {"HIL_SENSOR", "HIL_ACTUATOR_CONTROLS"} <= types   # the link's messages, both ways
    assert "pass_rate.png" in done.stdout and (out / "pass_rate.png").stat().st_size > 1000


def test_the_progress_line_counts_and_rates(monkeypatch):
    """Done over total (rows already on disk counted), passed, failed, errors; the rate from the
    gaps between runs, bursts included (two workers finishing at once)."""
    import io

    from flightnode.campaign import engine
    now = [100.0]
    monkeypatch.setattr(engine.time, "monotonic", lambda: now[0])
    stream = io.StringIO()
    p = engine.Progress(total=10, done=2, stream=stream, every_s=0.0, passed=1, errors=1)
    for gap, row in ((3.0, {"passed": True}), (0.0, {"passed": False}), (6.0, {"error": "X"}),
                     (0.0, {"passed": True})):
        now[0] += gap
        p.add(row)
    assert p.line() == "6/10 runs  3 passed  1 failed  2 errors  30/min  8 s left"
