"""``flightnode bench``: how fast the SITL runs and starts, each against its floor.

Speed of the loop:

* ``realtime_factor``: the full two-process lockstep loop (plant + node processes over TCP
  loopback, 250 Hz IMU, 1 kHz physics), simulated seconds over the wall seconds of the loop;
* ``floor_realtime_factor``: a bare HIL_SENSOR -> HIL_ACTUATOR_CONTROLS ping-pong between two
  processes over the same kind of socket, pymavlink ``pack`` and ``parse_buffer``, no physics,
  no control: the best any lockstep loop over this link can do;
* ``ratio_to_floor`` = floor / lockstep (1 = as fast as the bare link), each pair measured one
  right after the other;
* ``inprocess_realtime_factor``: the same world and controller in one process loop;
* ``harness_realtime_factor``: ``flightnode fly --in-process`` on the airframe's first scenario,
  which also logs the truth of every tick and runs the shadow estimator;
* ``peak_rss_mb``: peak resident memory of each process;
* ``gcs``: the lockstep loop again, its node without a ground-station link, with one and two
  pymavlink ground stations connected (each sending its HEARTBEAT, taking the default
  telemetry streams), and with those two while one of them floods the link with 10,000
  requests a second (``none``, ``clients``, ``flood``: medians of ``repeat`` runs in turns, each
  at least ``GCS_DURATION_S`` simulated, with the bytes the ground stations received).

Speed of the start, in seconds, each the median of ``repeat`` runs beside the floor of a bare
``python -c pass`` measured in the same run (``startup``): ``help`` (``flightnode --help``),
``usage_error`` (a mistyped option), ``node_ready`` (a flight node with its design cached, from
its start to its first answer to a HIL_SENSOR) and ``sitl_first_tick`` (``flightnode sitl``, from
its start to the plant's first simulated tick).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
IMU_RATE_HZ = 250.0
SPIN_S = 0.002  # the floor's spin before a blocking wait, as defined (SITL: DEFAULT_SPIN_S + back-off)
CLI = [sys.executable, "-m", "flightnode.cli"]
GCS_DURATION_S = 120.0   # simulated seconds of the runs with ground stations (at least)


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _result(text: str, who: str) -> dict:
    for line in text.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{who} printed no RESULT line:\n{text}")


class _GroundStation:
    """A ground station in a thread of the bench: HEARTBEAT every 0.2 s (so it is heard at
    once), everything the vehicle sends read and dropped; with ``flood``, 10,000
    REQUEST_MESSAGE a second on top."""

    def __init__(self, port: int, system: int, flood: bool) -> None:
        import threading
        self.port, self.system, self.flood = port, system, flood
        self.received = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        from pymavlink.dialects.v20 import common as mavlink2
        mav = mavlink2.MAVLink(None, srcSystem=self.system, srcComponent=190)
        heartbeat = mav.heartbeat_encode(6, 8, 0, 0, 4).pack(mav)
        request = mav.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(mav)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.setblocking(False)
            next_hb = next_flood = time.monotonic()
            while not self.stop.is_set():
                now = time.monotonic()
                if now >= next_hb:
                    next_hb = now + 0.2
                    sock.sendto(heartbeat, ("127.0.0.1", self.port))
                if self.flood and now >= next_flood:
                    next_flood = now + 0.01
                    for _ in range(100):   # 100 every 10 ms: 10,000 a second
                        sock.sendto(request, ("127.0.0.1", self.port))
                try:
                    while True:
                        self.received += len(sock.recv(65536))
                except (BlockingIOError, ConnectionRefusedError):
                    pass
                time.sleep(0.002)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)


def lockstep(airframe: str, duration_s: float, timeout_s: float = 120.0, gcs: str = "none") -> dict:
    """One two-process lockstep run; ``gcs``: none (no ground-station link), clients (two
    ground stations connected) or flood (one of them flooding)."""
    cli = CLI
    stations = []
    gcs_args = ["--gcs", "none"]
    if gcs != "none":
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        gcs_args = ["--gcs", f"udpin:127.0.0.1:{port}", "--state-dir", "none"]
        stations = [_GroundStation(port, 255, False), _GroundStation(port, 254, gcs == "flood")]
    plant = subprocess.Popen(cli + ["plant", "--airframe", airframe, "--hil", "tcp:127.0.0.1:0",
                                    "--duration", str(duration_s), "--json"],
                             cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = plant.stdout.readline()
        m = re.search(r"listening on tcp:[\d.]+:(\d+)", line)
        if not m:
            raise RuntimeError(f"plant did not start: {line}{plant.stderr.read()}")
        node = subprocess.Popen(cli + ["node", "--airframe", airframe, "--hil",
                                       f"tcp:127.0.0.1:{m.group(1)}", *gcs_args, "--json"],
                                cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        node_out, node_err = node.communicate(timeout=timeout_s)
        plant_out, plant_err = plant.communicate(timeout=timeout_s)
    finally:
        for p in (plant,) + ((node,) if "node" in locals() else ()):
            if p.poll() is None:
                p.kill()
                p.wait()
        for station in stations:
            station.close()
    pr, nr = _result(plant_out, "plant"), _result(node_out, "node")
    if pr["exit_code"] or nr["exit_code"]:
        raise RuntimeError(f"lockstep run failed: {pr['reason']} / {nr['reason']}\n{plant_err}{node_err}")
    # what the ground stations heard (a short run may end before they are heard at all)
    return {"realtime_factor": pr["realtime_factor"], "plant_rss_mb": pr["peak_rss_mb"],
            "node_rss_mb": nr["peak_rss_mb"], "gcs_bytes_received": sum(st.received for st in stations)}


# ------------------------------------------------------------------------------- the floor


def _recv(sock: socket.socket, spin_s: float) -> bytes:
    """Receive, polling without blocking for up to ``spin_s`` first (as the SITL loop does).

    Unlike the loop's ``SpinWait``, it does not yield between polls: measured side by side
    (eight runs of each, alternating), the bare ping-pong is no faster with the yield (62x
    against 66x, medians), so this is the faster floor."""
    if spin_s > 0.0:
        end = time.monotonic() + spin_s
        sock.setblocking(False)
        try:
            while True:
                try:
                    return sock.recv(65536)
                except BlockingIOError:
                    if time.monotonic() >= end:
                        break
        finally:
            sock.settimeout(10)
    return sock.recv(65536)


def _echo(port: int, spin_s: float) -> None:
    """Child of the floor: answer each HIL_SENSOR with a HIL_ACTUATOR_CONTROLS."""
    from pymavlink.dialects.v20 import common as mavlink2
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    controls = [0.0] * 16
    while True:
        data = _recv(sock, spin_s)
        if not data:
            break
        for msg in mav.parse_buffer(data) or ():
            if msg.get_msgId() == mavlink2.MAVLINK_MSG_ID_HIL_SENSOR:
                controls[2] = msg.xacc * 0.0 + 0.5
                sock.sendall(mav.hil_actuator_controls_encode(msg.time_usec, controls, 128, 1).pack(mav))
    print("RESULT " + json.dumps({"peak_rss_mb": _rss_mb()}), flush=True)


def floor(duration_s: float, spin_s: float) -> dict:
    from pymavlink.dialects.v20 import common as mavlink2
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=51)
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    server.settimeout(30)
    child = subprocess.Popen([sys.executable, "-m", "flightnode.bench", "--echo",
                              str(server.getsockname()[1]), "--spin", str(spin_s)], cwd=ROOT, env=ENV,
                             stdout=subprocess.PIPE, text=True)
    try:
        conn, _ = server.accept()
        server.close()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(10)
        ticks = int(round(duration_s * IMU_RATE_HZ))
        start = time.perf_counter()
        for k in range(ticks):
            t = k * 4000
            conn.sendall(mav.hil_sensor_encode(t, 0.1, 0.0, -9.8, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0,
                                               0b111111, 0).pack(mav))
            answered = False
            while not answered:
                data = _recv(conn, spin_s)
                if not data:
                    raise RuntimeError("floor echo process died")
                for msg in mav.parse_buffer(data) or ():
                    answered = answered or msg.get_msgId() == mavlink2.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
        wall = time.perf_counter() - start
        conn.close()
        out, _ = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    return {"floor_realtime_factor": duration_s / wall,
            "floor_round_trip_us": wall / ticks * 1e6,
            "floor_rss_mb": {"sender": _rss_mb(), "echo": _result(out, "echo")["peak_rss_mb"]}}


# ---------------------------------------------------------------------------- in-process


def _inprocess(airframe_name: str, duration_s: float) -> None:
    """Child: the plant's world and the flight controller in one loop (the same objects as the
    SITL's: the sensors the plant process samples, handed over as the node does, the commands
    through the channel map both ways as over the link)."""
    from aircraft.registry import find_airframe
    from controller.design_store import obtain_design
    from flightnode.harness import aiding_of
    from link.channels import decoder, encoder
    from sitl.world import World, WorldOptions

    airframe = find_airframe(airframe_name)
    stack = airframe.load_stack()
    world = World(WorldOptions(airframe=airframe_name), airframe)
    design = obtain_design(airframe, stack, stack.design_options(position=airframe.position_source),
                           compute_here=True)
    ctl = stack.controller(design, None, stack.law_for(None, None))
    to_wire, (_, to_physical) = encoder(airframe.wire_channels), decoder(airframe.wire_channels)
    controls = [0.0] * 16
    aided = bool(stack.sensors)
    fixes = None
    ticks = int(round(duration_s * IMU_RATE_HZ))
    start = time.perf_counter()
    for _ in range(ticks):
        accel, gyro = world.imu_sample()
        sample = world.slow_sensors()
        aiding = aiding_of(world.time_usec, sample, fixes) if aided else None
        to_wire(ctl.step(accel, gyro, None, aiding), controls)
        fixes = sample
        world.apply(to_physical(controls))
        if world.truth_due():  # the truth the plant process sends (HIL_STATE_QUATERNION)
            world.plant.truth()
        world.advance()
    wall = time.perf_counter() - start
    print("RESULT " + json.dumps({"inprocess_realtime_factor": duration_s / wall,
                                  "inprocess_rss_mb": _rss_mb()}), flush=True)


def inprocess(airframe: str, duration_s: float) -> dict:
    out = subprocess.run([sys.executable, "-m", "flightnode.bench", "--airframe", airframe,
                          "--inprocess", str(duration_s)],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
    return _result(out.stdout, "in-process run" + out.stderr)


def _harness(airframe_name: str, duration_s: float) -> None:
    """Child: ``fly_inprocess`` (truth logged every tick, shadow estimator) over the airframe's
    first scenario."""
    import dataclasses

    from aircraft.registry import find_airframe
    from controller.design_store import obtain_design
    from flightnode.args import position_of
    from flightnode.harness import fly_inprocess

    airframe = find_airframe(airframe_name)
    stack = airframe.load_stack()
    scenario = next(iter(airframe.load_scenarios().values()))
    design = obtain_design(airframe, stack, stack.design_options(
        position=position_of(airframe, scenario, None)), compute_here=True)
    log = fly_inprocess(airframe, design, dataclasses.replace(scenario, duration_s=duration_s))
    print("RESULT " + json.dumps({"harness_realtime_factor": log.sim_time_s / log.wall_time_s}),
          flush=True)


def harness(airframe: str, duration_s: float) -> dict:
    out = subprocess.run([sys.executable, "-m", "flightnode.bench", "--airframe", airframe,
                          "--harness", str(duration_s)],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
    return _result(out.stdout, "harness run" + out.stderr)


# ------------------------------------------------------------------------------- start-up


def _flightnode_command() -> list[str]:
    """The console script beside this interpreter (what a user types), else ``-m``."""
    script = Path(sys.executable).parent / "flightnode"
    return [str(script)] if script.is_file() else CLI


def _seconds(argv: list[str], expect: int) -> float:
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60)
    wall = time.perf_counter() - start
    if done.returncode != expect:
        raise RuntimeError(f"{' '.join(argv)} exited {done.returncode}, not {expect}: {done.stderr}")
    return wall


def node_ready_s(airframe: str) -> float:
    """A flight node started against a stand-in plant (a socket): seconds from its start to
    its answer to the first HIL_SENSOR."""
    from link.codec import pack_hil_sensor
    from link.contract import IMU_ONLY, MSG_ID_HEARTBEAT, MSG_ID_HIL_ACTUATOR_CONTROLS
    from link.mav import FrameParser, new_mavlink

    mav, parser = new_mavlink(1, 51), FrameParser(1)
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        server.settimeout(60)
        start = time.perf_counter()
        node = subprocess.Popen(CLI + ["node", "--airframe", airframe, "--gcs", "none", "--hil",
                                       f"tcp:127.0.0.1:{server.getsockname()[1]}"],
                                cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            conn, _ = server.accept()
            with conn:
                conn.settimeout(60)
                sent = False
                while True:
                    data = conn.recv(65536)
                    if not data:
                        raise RuntimeError(f"the node left: {node.communicate()[1].decode()}")
                    for m in parser.feed(data):
                        if m.get_msgId() == MSG_ID_HEARTBEAT and not sent:
                            conn.sendall(pack_hil_sensor(mav, 0, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.0,
                                                         0.0, 0.0, 0.0, 0.0, 0.0, 0.0, IMU_ONLY, 0))
                            sent = True
                        elif m.get_msgId() == MSG_ID_HIL_ACTUATOR_CONTROLS:
                            return time.perf_counter() - start
        finally:
            node.kill()
            node.wait()


def sitl_first_tick_s(airframe: str) -> float:
    """``flightnode sitl --lockstep`` (a free HIL port): seconds from its start to the plant's
    first simulated tick (the plant says it flies)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.perf_counter()
    session = subprocess.Popen(_flightnode_command() + ["sitl", "--airframe", airframe, "--lockstep",
                                                        "--duration", "1", "--hil",
                                                        f"tcp:127.0.0.1:{port}", "--gcs",
                                                        "udp:127.0.0.1:9"],
                               cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True)
    try:
        for line in session.stdout:
            if "flight node connected: flying" in line:
                return time.perf_counter() - start
        raise RuntimeError(f"the session never flew: {session.stderr.read()}")
    finally:
        session.communicate(timeout=60)


def startup(airframe: str, repeat: int, progress=lambda text: None) -> dict:
    """The start-up figures (module docstring), medians of ``repeat`` runs, with their floor."""
    flightnode = _flightnode_command()
    figures = {
        "python_floor": lambda: _seconds([sys.executable, "-c", "pass"], 0),
        "help": lambda: _seconds(flightnode + ["--help"], 0),
        "usage_error": lambda: _seconds(flightnode + ["fly", "--senario", "paper"], 2),
        "node_ready": lambda: node_ready_s(airframe),
        "sitl_first_tick": lambda: sitl_first_tick_s(airframe),
    }
    runs: dict[str, list[float]] = {name: [] for name in figures}
    for k in range(max(1, repeat)):
        for name, measure in figures.items():
            runs[name].append(measure())
        progress(f"start-up {k + 1}/{repeat}: " + ", ".join(f"{n} {v[-1]:.2f} s" for n, v in runs.items()))
    return {**{f"{n}_s": statistics.median(v) for n, v in runs.items()},
            "runs_s": runs}


def _warm_caches(airframe: str) -> None:
    """The design and the trim computed once before anything is timed (a first start
    computes them; the figures are those of a start with them cached)."""
    subprocess.run(CLI + ["design", "--airframe", airframe, "--json"], cwd=ROOT, env=ENV,
                   capture_output=True, timeout=600, check=True)
    subprocess.run(CLI + ["plant", "--airframe", airframe, "--hil", "tcp:127.0.0.1:0",
                          "--connect-timeout", "0.01"], cwd=ROOT, env=ENV, capture_output=True,
                   timeout=600)


def run(airframe: str, duration_s: float, repeat: int = 5, progress=lambda text: None) -> dict:
    """All figures. A shared machine is noisy, and its noise drifts over seconds, so the lockstep
    loop and the floor are measured in pairs, one right after the other (in turns, which first),
    ``repeat`` times: each speed is the median of its runs and ``ratio_to_floor`` the median
    of the pairs' ratios, not the ratio of the two medians; for an even count, the worse of
    the two middle values."""
    _warm_caches(airframe)
    pairs = []
    for k in range(max(1, repeat)):
        if k % 2:
            fl = floor(duration_s, SPIN_S)
            ls = lockstep(airframe, duration_s)
        else:
            ls = lockstep(airframe, duration_s)
            fl = floor(duration_s, SPIN_S)
        pairs.append((ls, fl, fl["floor_realtime_factor"] / ls["realtime_factor"]))
        progress(f"pair {len(pairs)}/{repeat}: lockstep {ls['realtime_factor']:.1f}x, "
                 f"floor {fl['floor_realtime_factor']:.1f}x, ratio {pairs[-1][2]:.2f}")
    ls = statistics.median_low(p[0]["realtime_factor"] for p in pairs)
    fl = statistics.median_low(p[1]["floor_realtime_factor"] for p in pairs)
    ratio = statistics.median_high(p[2] for p in pairs)
    fb = floor(duration_s, 0.0)
    ip = []
    for k in range(max(1, repeat)):
        ip.append(inprocess(airframe, duration_s))
        progress(f"in-process {k + 1}/{repeat}: {ip[-1]['inprocess_realtime_factor']:.1f}x")
    hs = harness(airframe, duration_s)
    gcs_runs: dict[str, list[float]] = {"none": [], "clients": [], "flood": []}
    heard: dict[str, list[int]] = {kind: [] for kind in gcs_runs}
    order = list(gcs_runs)
    for k in range(max(1, repeat)):
        for kind in order[k % 3:] + order[:k % 3]:   # in turns, which first
            # long enough that the link process (up within about half a second of the
            # node's start) serves its clients for most of the run
            run = lockstep(airframe, max(duration_s, GCS_DURATION_S), gcs=kind)
            gcs_runs[kind].append(run["realtime_factor"])
            heard[kind].append(run["gcs_bytes_received"])
        progress(f"ground stations {k + 1}/{repeat}: " + ", ".join(
            f"{kind} {v[-1]:.1f}x" for kind, v in gcs_runs.items()))
    st = startup(airframe, repeat, progress)
    return {
        "airframe": airframe,
        "duration_s": duration_s,
        "imu_rate_hz": IMU_RATE_HZ,
        "physics_rate_hz": 1000.0,
        "realtime_factor": ls,
        "realtime_factor_runs": [p[0]["realtime_factor"] for p in pairs],
        "floor_realtime_factor": fl,
        "floor_realtime_factor_runs": [p[1]["floor_realtime_factor"] for p in pairs],
        "ratio_to_floor": ratio,
        "ratio_to_floor_runs": [p[2] for p in pairs],
        "floor_round_trip_us": 1e6 / (IMU_RATE_HZ * fl),
        "floor_blocking_realtime_factor": fb["floor_realtime_factor"],
        "floor_blocking_round_trip_us": fb["floor_round_trip_us"],
        "inprocess_realtime_factor": statistics.median_low(r["inprocess_realtime_factor"] for r in ip),
        "inprocess_realtime_factor_runs": [r["inprocess_realtime_factor"] for r in ip],
        "harness_realtime_factor": hs["harness_realtime_factor"],
        "peak_rss_mb": {"plant": max(p[0]["plant_rss_mb"] for p in pairs),
                        "node": max(p[0]["node_rss_mb"] for p in pairs),
                        "inprocess": max(r["inprocess_rss_mb"] for r in ip),
                        **{f"floor_{k}": max(p[1]["floor_rss_mb"][k] for p in pairs)
                           for k in pairs[0][1]["floor_rss_mb"]}},
        "startup": st,
        "gcs": {**{f"{kind}_realtime_factor": statistics.median_low(v) for kind, v in gcs_runs.items()},
                "runs": gcs_runs, "bytes_received": heard},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="flightnode bench", description=__doc__.splitlines()[0])
    p.add_argument("--airframe", default="wing")
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run (default 60)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeat", type=int, default=5,
                   help="lockstep-and-floor pairs, and in-process runs; medians reported (default 5)")
    p.add_argument("--campaign", default=None, metavar="FILE",
                   help="instead: the campaign's runs per minute on a local cluster of 1 worker and "
                        "of one per core, in turns, --repeat rounds (campaigns/smoke.toml: 30 s a round)")
    p.add_argument("--echo", type=int, help=argparse.SUPPRESS)
    p.add_argument("--inprocess", type=float, help=argparse.SUPPRESS)
    p.add_argument("--harness", type=float, help=argparse.SUPPRESS)
    p.add_argument("--spin", type=float, default=SPIN_S, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error(f"--repeat must be at least 1, got {args.repeat}")
    if args.echo is not None:
        _echo(args.echo, args.spin)
        return 0
    if args.inprocess is not None:
        _inprocess(args.airframe, args.inprocess)
        return 0
    if args.harness is not None:
        _harness(args.airframe, args.harness)
        return 0
    def progress(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    if args.campaign is not None:
        from flightnode.campaign import throughput
        t = throughput.measure(args.campaign, (1, max(2, os.cpu_count() or 1)), args.repeat, progress)
        print(json.dumps(t) if args.json else throughput.text(t))
        return 0
    r = run(args.airframe, args.duration, args.repeat, progress=progress)
    if args.json:
        print(json.dumps(r))
        return 0
    rss = r["peak_rss_mb"]
    def runs(key: str, digits: int = 1) -> str:
        return ", ".join(f"{x:.{digits}f}" for x in r[key + "_runs"])

    print(f"two-process lockstep ({r['duration_s']:g} s simulated, 250 Hz IMU, 1 kHz physics): "
          f"{r['realtime_factor']:.1f}x real time, median of {runs('realtime_factor')} (target >= 25x)")
    print(f"floor, bare HIL_SENSOR -> HIL_ACTUATOR_CONTROLS ping-pong: {r['floor_realtime_factor']:.1f}x "
          f"({r['floor_round_trip_us']:.0f} us per round trip), median of {runs('floor_realtime_factor')}")
    print(f"  same with blocking waits (no spin): {r['floor_blocking_realtime_factor']:.1f}x "
          f"({r['floor_blocking_round_trip_us']:.0f} us per round trip)")
    print(f"ratio floor / lockstep: {r['ratio_to_floor']:.2f}, median of the pairs' "
          f"{runs('ratio_to_floor', 2)} (target <= 2)")
    print(f"in-process plant + controller: {r['inprocess_realtime_factor']:.1f}x real time, median of "
          f"{runs('inprocess_realtime_factor')} (target >= 50x)")
    print(f"  flightnode fly --in-process (truth logged, shadow observer): "
          f"{r['harness_realtime_factor']:.1f}x real time")
    print("peak RSS: " + ", ".join(f"{k} {v:.0f} MB" for k, v in rss.items()))
    g = r["gcs"]
    print(f"lockstep with the ground-station link (median of {args.repeat}): none "
          f"{g['none_realtime_factor']:.1f}x, two ground stations {g['clients_realtime_factor']:.1f}x, "
          f"two with one flooding 10,000 requests/s {g['flood_realtime_factor']:.1f}x")
    st = r["startup"]
    floor_s = st["python_floor_s"]
    print(f"start-up (median of {args.repeat}; python -c pass takes {floor_s:.3f} s here): "
          f"--help {st['help_s']:.3f} s, a mistyped option {st['usage_error_s']:.3f} s (target 0.3), "
          f"a flight node with its design cached answers its first HIL_SENSOR after "
          f"{st['node_ready_s']:.3f} s (target 1), sitl flies its first tick after "
          f"{st['sitl_first_tick_s']:.3f} s (target 2)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
