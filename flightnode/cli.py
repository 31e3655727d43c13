"""The ``flightnode`` command line: trim, design, fly, plant, node, sitl, bench.

Every user error (unknown airframe, malformed parameter, infeasible flight condition, bad
option) ends in one line naming the cause and exit code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable, Sequence

from aircraft.airframe import AirframeError, load_airframe
from aircraft.trim import TrimError, ctrb_rank, linearise, name_modes, obsv_rank, trim_level
from controller.design import DesignError, DesignOptions, build_design
from flightnode.args import EXIT_USAGE, positive_float, table
from flightnode.fly import add_fly
from flightnode.mavlink_cli import add_subcommands

class UsageError(ValueError):
    """A bad option value the user can fix."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad option in one line (no usage dump), exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _add_airframe(p: argparse.ArgumentParser) -> None:
    p.add_argument("--airframe", default="wing", help="airframe folder under aircraft/ (default wing)")
    p.add_argument("--airspeed", type=positive_float, default=15.0, metavar="M_S",
                   help="design (trim) airspeed, m/s (default 15)")


def _complex_pairs(values) -> list[list[float]]:
    return [[float(complex(z).real), float(complex(z).imag)] for z in values]


def trim_report(args: argparse.Namespace) -> dict:
    frame = load_airframe(args.airframe)
    trim = trim_level(frame, args.airspeed)
    model = linearise(frame, trim)
    return {
        "airframe": frame.name,
        "trim": trim.as_dict(),
        "modes": [{"name": n, "eigenvalue": [z.real, z.imag]} for n, z in name_modes(model.A)],
        "eigenvalues": _complex_pairs(z for _, z in name_modes(model.A)),
        "ctrb_rank": ctrb_rank(model),
        "obsv_rank": obsv_rank(model),
        "A": model.A.tolist(),
        "B": model.B.tolist(),
        "C_f": model.C_f.tolist(),
        "D_f": model.D_f.tolist(),
        "a_q_per_f_m": model.a_q_per_f_m,
    }


def cmd_trim(args: argparse.Namespace) -> int:
    report = trim_report(args)
    if args.json:
        print(json.dumps(report))
        return 0
    t = report["trim"]
    deg = math.degrees
    print(f"Trim of {report['airframe']}: steady level flight at {t['airspeed_mps']:.2f} m/s, "
          f"{t['altitude_m']:.0f} m above ground")
    print(table([
        ("alpha", f"{deg(t['alpha_rad']):.3f}", "deg"), ("theta", f"{deg(t['theta_rad']):.3f}", "deg"),
        ("beta", f"{deg(t['beta_rad']):.3f}", "deg"), ("phi", f"{deg(t['phi_rad']):.3f}", "deg"),
        ("elevator dE", f"{deg(t['elevator_rad']):.3f}", "deg"),
        ("aileron dA", f"{deg(t['aileron_rad']):.3f}", "deg"),
        ("thrust F", f"{t['thrust_n']:.4f}", "N"), ("prop torque Q", f"{t['torque_nm']:.5f}", "N.m"),
        ("rotor omega", f"{t['omega_radps']:.1f}", f"rad/s ({t['omega_radps'] * 60 / (2 * math.pi):.0f} rpm)"),
        ("motor voltage V", f"{t['voltage_v']:.3f}", "V"),
        ("CL_max", f"{t['cl_max']:.3f}", f"at alpha {deg(t['alpha_stall_rad']):.1f} deg"),
        ("stall speed", f"{t['stall_speed_mps']:.2f}", "m/s"),
    ], ("quantity", "value", "unit")))
    print()
    print("Open-loop modes of A (x = u, v, w, p, q, r, phi, theta):")
    rows = []
    for m in report["modes"]:
        re, im = m["eigenvalue"]
        if im < 0:
            continue
        wn = math.hypot(re, im)
        rows.append((m["name"], f"{re:.4f}" + (f" ± {im:.4f}j" if im > 0 else ""),
                     f"{-re / wn:.3f}" if im > 0 else "-",
                     f"{1 / abs(re):.2f}" if re != 0 else "inf"))
    print(table(rows, ("mode", "eigenvalue (1/s)", "damping", "time constant (s)")))
    print()
    print(f"controllability rank [B AB … A^7 B], U = (dE, dA, F): {report['ctrb_rank']} of 8")
    print(f"observability rank, IMU output (specific force, body rates): {report['obsv_rank']} of 8")
    return 0


def design_report(args: argparse.Namespace) -> dict:
    frame = load_airframe(args.airframe)
    design = build_design(frame, DesignOptions(method=args.design, airspeed_mps=args.airspeed,
                                               min_real_part=args.min_real_part))
    p = design.nominal
    fit = design.propeller_fit
    return {
        "airframe": frame.name,
        "method": args.design,
        "trim": p.model.trim.as_dict(),
        "K": p.K.tolist(), "K_i": p.K_i.tolist(), "G": p.G.tolist(), "L": p.observer.L.tolist(),
        "controller_poles": _complex_pairs(p.controller_poles),
        "observer_poles": _complex_pairs(p.observer.poles_continuous),
        # After the acquisition: the improved observer's cruise (Kalman) gain, 8 states + 3
        # gyro biases, and the continuous-equivalent poles of its error dynamics.
        "L_cruise": p.observer.L_cruise_prop.tolist(),
        "observer_poles_cruise": _complex_pairs(p.observer.poles("improved", cruise=True)),
        "acquisition_s": design.options.acquisition_s,
        "schedule_airspeeds_mps": design.airspeeds_mps.tolist(),
        "propeller_fit": {"kf_omega": fit.prop.kf_omega, "kf_chi": fit.prop.kf_chi,
                          "kq_omega": fit.prop.kq_omega, "kq_u": fit.prop.kq_u,
                          "kq_chi": fit.prop.kq_chi, "thrust_rms_n": fit.thrust_rms_n},
    }


def _matrix(name: str, m) -> str:
    rows = ["  [" + "  ".join(f"{v:9.4f}" for v in row) + "]" for row in m]
    return f"{name} =\n" + "\n".join(rows)


def cmd_design(args: argparse.Namespace) -> int:
    report = design_report(args)
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"Design of {report['airframe']} by {report['method']} at "
          f"{report['trim']['airspeed_mps']:.1f} m/s (scheduled at "
          f"{', '.join(f'{v:g}' for v in report['schedule_airspeeds_mps'])} m/s)")
    print("x = (u, v, w, p, q, r, phi, theta), U = (dE, dA, F), Y_c = (u, phi, gamma)")
    for name in ("K", "K_i", "G", "L"):
        print(_matrix(name, report[name]))
    print("controller poles (1/s): " + ", ".join(f"{re:.3f}{im:+.3f}j" for re, im in report["controller_poles"]))
    print(f"observer poles (1/s), first {report['acquisition_s']:g} s: "
          + ", ".join(f"{re:.3f}" for re, _ in report["observer_poles"]))
    print(_matrix("L_cruise (x + gyro biases)", report["L_cruise"]))
    print("observer poles (1/s), cruise: "
          + ", ".join(f"{re:.3f}{im:+.3f}j" for re, im in report["observer_poles_cruise"]))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flightnode", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("trim", help="trim point, open-loop modes and ranks of an airframe")
    _add_airframe(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_trim)
    p = sub.add_parser("design", help="gains K, K_i, G, L and poles of the u/phi/gamma law")
    _add_airframe(p)
    p.add_argument("--design", choices=("poles", "lqr"), default="lqr",
                   help="LQR (default) or the paper's pole rule")
    p.add_argument("--min-real-part", type=float, default=1.0, metavar="PER_S",
                   help="slowest allowed closed-loop real part, 1/s (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_design)
    add_fly(sub, positive_float)
    add_subcommands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed one line of usage error
        return int(exc.code or 0)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except (AirframeError, TrimError, DesignError, UsageError, FileNotFoundError) as exc:
        print(f"flightnode {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into a pager that closed (``| head``)
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
