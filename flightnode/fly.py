"""``flightnode fly``: fly a scenario, print its summary table, save JSON / CSV / plots.

By default the flight is flown over MAVLink by two processes in lockstep (the plant and the
flight node, :mod:`flightnode.mavlink_fly`); ``--in-process`` flies the same world and
controller in this process (:func:`flightnode.harness.fly_inprocess`). Both give the same
:class:`FlightLog`, hence the same metrics, JSON, CSV and plots (equal within the noise).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from aircraft.airframe import load_airframe
from controller.design import DesignOptions, build_design
from controller.scenarios import SCENARIOS
from flightnode.args import EXIT_USAGE, table
from flightnode.harness import FlightLog, RunOptions, fly_inprocess
from flightnode.metrics import evaluate

EXIT_FLY_FAILED = 3
"""The MAVLink flight could not be flown to its end (a process failed or timed out)."""


def summary(report: dict) -> str:
    deg = math.degrees
    over = {"mavlink": ", over MAVLink", "in-process": ", in-process"}.get(report.get("transport"), "")
    out = [f"Scenario {report['scenario']} ({report['observer']} observer flying{over}): "
           f"{report['sim_time_s']:.1f} s simulated in {report['wall_time_s']:.1f} s "
           f"({report['realtime_factor']:.1f}x real time)", ""]
    rows = [(s["segment"], s["output"], f"{s['step']:+.3f}", f"{s['settling_time_s']:.2f}",
             f"{s['overshoot_pct']:.1f}") for s in report["steps"]]
    if rows:
        out += [table(rows, ("segment", "output", "step", "settling (s, 2 %)", "overshoot (%)")), ""]
    rows = [(e["segment"], f"{e['u']:+.3f}", f"{deg(e['phi']):+.2f}", f"{deg(e['gamma']):+.2f}")
            for e in report["steady_errors"]]
    out += [table(rows, ("segment", "steady e_u (m/s)", "e_phi (deg)", "e_gamma (deg)")), ""]
    rms, safe = report["tracking_rms"], report["safety"]
    out += [table([(f"{rms['u']:.3f}", f"{deg(rms['phi']):.2f}", f"{deg(rms['gamma']):.2f}",
                    f"{safe['altitude_change_max_m']:.1f}", f"{deg(safe['bank_max_rad']):.1f}")],
                  ("RMS e_u (m/s)", "RMS e_phi (deg)", "RMS e_gamma (deg)",
                   "max |altitude change| (m)", "max |phi| (deg)")), ""]
    rows = [(k, f"{v['convergence_time_s']:.2f}", f"{v['u_bias_steady_mps']:+.3f}",
             f"{v['u_rms_mps']:.3f}", "flying" if v["flying"] else "shadow")
            for k, v in report["estimation"].items()]
    out += [table(rows, ("observer", "convergence (s)", "steady u^ bias (m/s)", "RMS u^-u (m/s)",
                          "role")), ""]
    rows = [(c["name"], "-" if c["value"] is None else f"{c['value']:.4g}",
             f"{c['relation']} {c['limit']:.4g}" if c["limit"] is not None else "-",
             "ok" if c["ok"] else "FAILED") for c in report["claims"]]
    out += [table(rows, ("claim", "value", "limit", "held")), "",
            "PASSED" if report["passed"] else "FAILED"]
    return "\n".join(out)


def plot(log: FlightLog, path: str) -> None:
    """Figures like paper 000 Figs. 8-13: states, outputs vs references, controls, IMU, errors."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = log["t_s"]
    fig, ax = plt.subplots(3, 2, figsize=(13, 11), sharex=True)
    a = ax[0, 0]
    for c in ("v", "w", "p", "q", "r"):
        a.plot(t, log[c], label=c)
    a.set_title("states X (SI, body axes)"); a.legend(ncol=5, fontsize=8)
    a = ax[0, 1]
    a.plot(t, log["u"], label="u"); a.plot(t, log["u_ref"], "--", label="u ref")
    a.set_title("airspeed u (m/s)"); a.legend(fontsize=8)
    a = ax[1, 0]
    for c, ref in (("phi", "phi_ref"), ("gamma", "gamma_flown")):
        a.plot(t, log[c], label=c); a.plot(t, log[ref], "--", label=f"{c} ref (flown)")
    a.plot(t, log["gamma_ref"], ":", label="gamma asked")
    a.set_title("outputs phi, gamma (rad) against references"); a.legend(fontsize=8)
    a = ax[1, 1]
    a.plot(t, log["delta_left_rad"], label="left elevon (rad)")
    a.plot(t, log["delta_right_rad"], label="right elevon (rad)")
    a2 = a.twinx(); a2.plot(t, log["voltage_v"], "k", lw=0.8, label="motor (V)"); a2.set_ylabel("V")
    a.set_title("controls U"); a.legend(fontsize=8, loc="upper left")
    a = ax[2, 0]
    for c in ("accel_x", "accel_y", "accel_z"):
        a.plot(t, log[c], lw=0.5, label=c + " (m/s2)")
    for c in ("gyro_x", "gyro_y", "gyro_z"):
        a.plot(t, log[c], lw=0.5, label=c + " (rad/s)")
    a.set_title("IMU: specific force and body rates"); a.legend(ncol=2, fontsize=7)
    a = ax[2, 1]
    a.plot(t, log["u_est"] - log["u"], label=f"u^ - u ({log.observer})")
    a.plot(t, log["u_est_shadow"] - log["u"], label=f"u^ - u ({log.shadow})")
    a.plot(t, log["phi_est"] - log["phi"], label="phi^ - phi (rad)")
    a.plot(t, log["theta_est"] - log["theta"], label="theta^ - theta (rad)")
    a.set_ylim(-1.5, 1.5); a.set_title("estimation errors"); a.legend(fontsize=8)
    for a in ax[2]:
        a.set_xlabel("simulated time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def cmd_fly(args: argparse.Namespace) -> int:
    if args.log and args.in_process:
        print("flightnode fly: error: --log records the MAVLink link; it needs the MAVLink path "
              "(drop --in-process)", file=sys.stderr)
        return EXIT_USAGE
    frame = load_airframe(args.airframe)
    design = build_design(frame, DesignOptions(method=args.design, airspeed_mps=args.airspeed))
    if args.scenario == "sensitivity":
        return _cmd_sensitivity(args, design)
    scenario = SCENARIOS[args.scenario]

    def progress(t: float, total: float) -> None:
        if not args.json:
            print(f"\r  flying {scenario.name}: {t:5.1f} / {total:.0f} s", end="", file=sys.stderr, flush=True)

    options = RunOptions(observer=args.observer, seed=args.seed)
    if args.in_process:
        log = fly_inprocess(design, scenario, options, progress=progress)
    else:
        from flightnode.mavlink_fly import FlyError, MavlinkOptions, fly_mavlink
        try:
            log = fly_mavlink(design, scenario, options,
                              MavlinkOptions(tlog=args.log), progress=progress)
        except FlyError as exc:
            if not args.json:
                print(file=sys.stderr)
            print(f"flightnode fly: {exc}", file=sys.stderr)
            return EXIT_FLY_FAILED
    if not args.json:
        print(file=sys.stderr)
    report = evaluate(log, design)
    report["design"] = args.design
    report["transport"] = "in-process" if args.in_process else "mavlink"
    if args.csv:
        log.write_csv(args.csv)
    if args.plot:
        plot(log, args.plot)
    if args.json:
        print(json.dumps(report, default=float))
    else:
        print(summary(report))
        for what, path in (("CSV", args.csv), ("plot", args.plot), ("MAVLink log", args.log)):
            if path:
                print(f"{what} saved to {path}")
    return 0 if report["passed"] else 1


def _cmd_sensitivity(args: argparse.Namespace, design) -> int:
    """The sweep of ``flightnode.sensitivity``: many short level flights, in one process (its
    plant propeller is deliberately off its table, which a plant process cannot be told)."""
    from flightnode import sensitivity
    report = sensitivity.run_sensitivity(design, seed=args.seed, observer=args.observer)
    if args.plot:
        sensitivity.plot(report, args.plot)
    if args.json:
        print(json.dumps(report))
    else:
        print(sensitivity.summary(report))
        if args.plot:
            print(f"plot saved to {args.plot}")
    return 0


def add_fly(sub: argparse._SubParsersAction, positive_float) -> None:
    p = sub.add_parser("fly", help="fly a scenario in closed loop and check its claims")
    p.add_argument("--airframe", default="wing")
    p.add_argument("--airspeed", type=positive_float, default=15.0, metavar="M_S")
    p.add_argument("--scenario", choices=sorted(SCENARIOS) + ["sensitivity"], required=True)
    p.add_argument("--in-process", action="store_true",
                   help="plant and controller in this process (fast) instead of two processes "
                        "over MAVLink (the default)")
    p.add_argument("--observer", choices=("improved", "baseline"), default="improved")
    p.add_argument("--design", choices=("lqr", "poles"), default="lqr")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png")
    p.add_argument("--csv", metavar="FILE.csv")
    p.add_argument("--log", metavar="FILE.tlog",
                   help="record every MAVLink message both ways (MAVLink path only)")
    p.set_defaults(func=cmd_fly)
