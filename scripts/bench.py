"""Benchmark of the SITL loop (issue 4): ``python scripts/bench.py [--duration 60] [--json]``.

* ``realtime_factor``: the full two-process lockstep loop (plant + node processes over TCP
  loopback, 250 Hz IMU, 1 kHz physics), simulated seconds over the wall seconds of the loop;
* ``floor_realtime_factor``: a bare HIL_SENSOR -> HIL_ACTUATOR_CONTROLS ping-pong between two
  processes over the same kind of socket, pymavlink ``pack`` and ``parse_buffer``, no physics,
  no control: the best any lockstep loop over this link can do;
* ``ratio_to_floor`` = floor / lockstep (1 = as fast as the bare link), each pair measured one
  right after the other;
* ``inprocess_realtime_factor``: the same world and controller in one process loop;
* ``harness_realtime_factor``: ``flightnode fly --in-process`` on the level scenario, which
  also logs the truth of every tick and runs the shadow observer (the comparison of the two);
* ``peak_rss_mb``: peak resident memory of each process.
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


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _result(text: str, who: str) -> dict:
    for line in text.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{who} printed no RESULT line:\n{text}")


def lockstep(duration_s: float, timeout_s: float = 120.0) -> dict:
    cli = [sys.executable, "-m", "flightnode.cli"]
    plant = subprocess.Popen(cli + ["plant", "--hil", "tcp:127.0.0.1:0", "--duration", str(duration_s),
                                    "--json"], cwd=ROOT, env=ENV, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        line = plant.stdout.readline()
        m = re.search(r"listening on tcp:[\d.]+:(\d+)", line)
        if not m:
            raise RuntimeError(f"plant did not start: {line}{plant.stderr.read()}")
        node = subprocess.Popen(cli + ["node", "--hil", f"tcp:127.0.0.1:{m.group(1)}", "--gcs", "none",
                                       "--json"], cwd=ROOT, env=ENV, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        node_out, node_err = node.communicate(timeout=timeout_s)
        plant_out, plant_err = plant.communicate(timeout=timeout_s)
    finally:
        for p in (plant,) + ((node,) if "node" in locals() else ()):
            if p.poll() is None:
                p.kill()
                p.wait()
    pr, nr = _result(plant_out, "plant"), _result(node_out, "node")
    if pr["exit_code"] or nr["exit_code"]:
        raise RuntimeError(f"lockstep run failed: {pr['reason']} / {nr['reason']}\n{plant_err}{node_err}")
    return {"realtime_factor": pr["realtime_factor"], "plant_rss_mb": pr["peak_rss_mb"],
            "node_rss_mb": nr["peak_rss_mb"]}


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
    child = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--echo",
                              str(server.getsockname()[1]), "--spin", str(spin_s)], cwd=ROOT, env=ENV, stdout=subprocess.PIPE, text=True)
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


def _inprocess(duration_s: float) -> None:
    """Child: the plant world and the flight controller in one loop (same objects as SITL)."""
    from controller.design import DesignOptions, build_design
    from controller.flight_controller import FlightController
    from sitl.plant_process import SimWorld, WorldOptions

    world = SimWorld(WorldOptions())
    ctl = FlightController(build_design(world.airframe, DesignOptions()))
    emax, vb = world.elevon_max_rad, world.battery_voltage_v
    ticks = int(round(duration_s * IMU_RATE_HZ))
    start = time.perf_counter()
    for _ in range(ticks):
        accel, gyro = world.imu_sample()
        cmd = ctl.step(accel, gyro)
        world.apply(world.controls_to_actuators((cmd.delta_left_rad / emax, cmd.delta_right_rad / emax,
                                                 cmd.voltage_v / vb)))
        if world.gps_due() or world.truth_due():  # the truth the plant process sends (GPS, HIL_STATE_QUATERNION)
            world.plant.truth()
        world.advance()
    wall = time.perf_counter() - start
    print("RESULT " + json.dumps({"inprocess_realtime_factor": duration_s / wall,
                                  "inprocess_rss_mb": _rss_mb()}), flush=True)


def inprocess(duration_s: float) -> dict:
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--inprocess", str(duration_s)],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
    return _result(out.stdout, "in-process run" + out.stderr)


def _harness(duration_s: float) -> None:
    """Child: ``fly_inprocess`` (truth logged every tick, shadow observer) over level flight."""
    import dataclasses

    from aircraft.airframe import load_airframe
    from controller.design import DesignOptions, build_design
    from controller.scenarios import SCENARIOS
    from flightnode.harness import fly_inprocess

    design = build_design(load_airframe("wing"), DesignOptions())
    log = fly_inprocess(design, dataclasses.replace(SCENARIOS["level"], duration_s=duration_s))
    print("RESULT " + json.dumps({"harness_realtime_factor": log.sim_time_s / log.wall_time_s}),
          flush=True)


def harness(duration_s: float) -> dict:
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--harness", str(duration_s)],
                         cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
    return _result(out.stdout, "harness run" + out.stderr)


def run(duration_s: float, repeat: int = 5, progress=lambda text: None) -> dict:
    """All figures. This VM is noisy, and its noise drifts over seconds, so the lockstep loop
    and the floor are measured in pairs, one right after the other (in turns, which first),
    ``repeat`` times: each speed is the median of its runs and ``ratio_to_floor`` the median
    of the pairs' ratios, not the ratio of the two medians; for an even count, the worse of
    the two middle values."""
    pairs = []
    for k in range(max(1, repeat)):
        if k % 2:
            fl = floor(duration_s, SPIN_S)
            ls = lockstep(duration_s)
        else:
            ls = lockstep(duration_s)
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
        ip.append(inprocess(duration_s))
        progress(f"in-process {k + 1}/{repeat}: {ip[-1]['inprocess_realtime_factor']:.1f}x")
    hs = harness(duration_s)
    return {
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
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench", description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run (default 60)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeat", type=int, default=5,
                   help="lockstep-and-floor pairs, and in-process runs; medians reported (default 5)")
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
        _inprocess(args.inprocess)
        return 0
    if args.harness is not None:
        _harness(args.harness)
        return 0
    r = run(args.duration, args.repeat, progress=lambda text: print(text, file=sys.stderr, flush=True))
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
