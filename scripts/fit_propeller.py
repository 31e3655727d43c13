"""Fit paper 000's propeller model (eq. 7-8) to the APC 8x6E table and compare with Appendix A.

Usage: python scripts/fit_propeller.py [--csv PATH] [--png FILE] [--json]

Prints the fitted constants beside the paper's, the residuals (fit region and whole table),
and thrust at 1000 rad/s (static and 10 m/s) from the table, the fit and the paper; saves a
4-panel figure like paper 000 Figs. 4-7 (thrust, torque, efficiency vs J; torque vs thrust).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))  # run as a file, the repo's packages are not on the path

from aircraft.propulsion import (  # noqa: E402
    APC_8X6E_DIAMETER_M,
    PAPER_000_PROPELLER,
    RHO_SEA_LEVEL_KGPM3,
    ApcRawData,
    FitResult,
    PropellerTable,
    ResidualStats,
    SimplifiedPropeller,
    fit_simplified,
    load_apc_table,
    residual_stats,
    simplified_thrust_n,
    simplified_torque_nm,
)

logger = logging.getLogger("fit_propeller")

DEFAULT_CSV = REPO_ROOT / "aircraft" / "wing" / "apc_8x6e_per3.csv"
PLOT_RPM_ROWS = (4000.0, 7000.0, 10000.0, 13000.0)
CHECK_OMEGA_RADPS = 1000.0
CHECK_SPEEDS_MPS = (0.0, 10.0)
CONSTANT_LABELS = {
    "kf_omega": "Kf_omega  [N s^2]",
    "kf_chi": "Kf_chi    [N s^2/m]",
    "kq_omega": "Kq_omega  [N m s^2]",
    "kq_u": "Kq_u      [N s^2/m]",
    "kq_chi": "Kq_chi    [N s^2]",
}


def _checks(table: PropellerTable, fit: SimplifiedPropeller) -> list[dict[str, float]]:
    rows = []
    for speed in CHECK_SPEEDS_MPS:
        thrust_table, torque_table = table.thrust_torque(
            CHECK_OMEGA_RADPS, speed, RHO_SEA_LEVEL_KGPM3
        )
        rows.append(
            {
                "omega_radps": CHECK_OMEGA_RADPS,
                "airspeed_mps": speed,
                "thrust_table_n": thrust_table,
                "thrust_fit_n": float(simplified_thrust_n(CHECK_OMEGA_RADPS, speed, fit)),
                "thrust_paper_n": float(
                    simplified_thrust_n(CHECK_OMEGA_RADPS, speed, PAPER_000_PROPELLER)
                ),
                "torque_table_nm": torque_table,
                "torque_fit_nm": float(simplified_torque_nm(CHECK_OMEGA_RADPS, speed, fit)),
                "torque_paper_nm": float(
                    simplified_torque_nm(CHECK_OMEGA_RADPS, speed, PAPER_000_PROPELLER)
                ),
            }
        )
    return rows


def _report_text(
    raw: ApcRawData,
    result: FitResult,
    residuals: dict[str, ResidualStats],
    checks: list[dict[str, float]],
) -> str:
    lines = [
        f"APC 8x6E PER3 table: {raw.rpm.size} points, D = {APC_8X6E_DIAMETER_M} m, "
        f"rho = {result.rho_kgpm3} kg/m^3",
        f"fit region: rpm {result.rpm_range[0]:.0f}..{result.rpm_range[1]:.0f}, "
        f"J {result.j_range[0]:.2f}..{result.j_range[1]:.2f} ({result.n_points} points)",
        "",
        f"{'constant':<22}{'fitted':>14}{'paper App. A':>15}{'fit/paper':>11}",
    ]
    for name, label in CONSTANT_LABELS.items():
        fitted = getattr(result.prop, name)
        paper = getattr(PAPER_000_PROPELLER, name)
        lines.append(f"{label:<22}{fitted:>14.5e}{paper:>15.5e}{fitted / paper:>11.2f}")
    lines += ["", "residuals, model - table"]
    lines.append(f"{'':<22}" + "".join(f"{key.replace('_', ' '):>19}" for key in residuals))
    for field, label in (
        ("thrust_rms_n", "thrust RMS [N]"),
        ("thrust_max_abs_n", "thrust max|.| [N]"),
        ("torque_rms_nm", "torque RMS [N m]"),
        ("torque_max_abs_nm", "torque max|.| [N m]"),
        ("n_points", "points"),
    ):
        lines.append(
            f"{label:<22}" + "".join(f"{getattr(s, field):>19.4g}" for s in residuals.values())
        )
    check_title = f"check at omega = {CHECK_OMEGA_RADPS:.0f} rad/s"
    lines += ["", f"{check_title:<33}{'table':>9}{'fit':>9}{'paper':>9}"]
    for row in checks:
        for quantity, unit, unit_label in (("thrust", "n", "N"), ("torque", "nm", "N m")):
            label = f"{quantity} at U = {row['airspeed_mps']:.0f} m/s [{unit_label}]"
            values = (row[f"{quantity}_{src}_{unit}"] for src in ("table", "fit", "paper"))
            lines.append(f"{label:<33}" + "".join(f"{v:>9.4g}" for v in values))
    return "\n".join(lines)


def _plot(raw: ApcRawData, result: FitResult, png: Path) -> None:
    """Table points (markers) against eq. 7-8 fitted (solid) and Appendix A (dotted)."""
    fit = result.prop
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    ax_f, ax_q, ax_eta, ax_qf = axes.ravel()
    for ax in (ax_f, ax_q, ax_eta):
        ax.axvspan(0.0, result.j_range[0], color="0.92", label="outside fit region")
    j_all = raw.advance_ratio(APC_8X6E_DIAMETER_M)
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(PLOT_RPM_ROWS)))
    for rpm, colour in zip(PLOT_RPM_ROWS, colours):
        sel = raw.rpm == rpm
        omega = rpm * 2.0 * np.pi / 60.0
        j_tab, u_tab = j_all[sel], raw.airspeed_mps[sel]
        f_tab, q_tab = raw.thrust_n[sel], raw.torque_nm[sel]
        ax_f.plot(j_tab, f_tab, "o", ms=3.5, color=colour, label=f"table {rpm:.0f} rpm")
        ax_q.plot(j_tab, q_tab, "o", ms=3.5, color=colour)
        ax_eta.plot(j_tab, f_tab * u_tab / (q_tab * omega), "o", ms=3.5, color=colour)
        ax_qf.plot(f_tab, q_tab, "o", ms=3.5, color=colour)
        j = np.linspace(0.0, j_tab.max(), 100)
        u = j * omega / (2.0 * np.pi) * APC_8X6E_DIAMETER_M
        for prop, style in ((fit, "-"), (PAPER_000_PROPELLER, ":")):
            f_mod = simplified_thrust_n(omega, u, prop)
            q_mod = simplified_torque_nm(omega, u, prop)
            # Efficiency only where both are positive: beyond, eq. 7-8 cross zero and it diverges.
            eta = np.where((f_mod > 0.0) & (q_mod > 0.0), f_mod * u / (q_mod * omega), np.nan)
            ax_f.plot(j, f_mod, style, color=colour, lw=1.2)
            ax_q.plot(j, q_mod, style, color=colour, lw=1.2)
            ax_eta.plot(j, eta, style, color=colour, lw=1.2)
            ax_qf.plot(f_mod, q_mod, style, color=colour, lw=1.2)
    ax_f.plot([], [], "k-", label="eq. 7-8 fitted")
    ax_f.plot([], [], "k:", label="eq. 7-8 paper App. A")
    for ax, xlabel, ylabel, title in (
        (ax_f, "advance ratio J = U/(nD)", "thrust F [N]", "thrust vs J (cf. Fig. 4)"),
        (ax_q, "advance ratio J", "torque Q [N m]", "torque vs J (cf. Fig. 5)"),
        (ax_eta, "advance ratio J", "efficiency F U / (Q omega)", "efficiency vs J (cf. Fig. 6)"),
        (ax_qf, "thrust F [N]", "torque Q [N m]", "torque vs thrust (cf. Fig. 7)"),
    ):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
    ax_eta.set_ylim(0.0, 1.0)
    ax_f.legend(fontsize=8)
    fig.suptitle("APC 8x6E: PER3 table vs paper 000 eq. 7-8")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--csv", type=Path, default=DEFAULT_CSV, help="APC PER3 CSV")
    parser.add_argument("--png", type=Path, default=Path("fit_propeller.png"), help="figure file")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")

    try:
        raw = load_apc_table(args.csv)
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    table = PropellerTable.from_raw(raw, APC_8X6E_DIAMETER_M)
    result = fit_simplified(raw)
    region = {"rpm_range": result.rpm_range, "j_range": result.j_range}
    residuals = {
        "fit_region": residual_stats(raw, result.prop, **region),
        "fit_whole_table": residual_stats(raw, result.prop),
        "paper_region": residual_stats(raw, PAPER_000_PROPELLER, **region),
        "paper_whole_table": residual_stats(raw, PAPER_000_PROPELLER),
    }
    checks = _checks(table, result.prop)
    _plot(raw, result, args.png)

    if args.json:
        print(
            json.dumps(
                {
                    "fitted": dataclasses.asdict(result.prop),
                    "paper": dataclasses.asdict(PAPER_000_PROPELLER),
                    "region": {
                        **region,
                        "n_points": result.n_points,
                        "rho_kgpm3": result.rho_kgpm3,
                    },
                    "residuals": {k: dataclasses.asdict(v) for k, v in residuals.items()},
                    "checks": checks,
                    "png": str(args.png),
                }
            )
        )
    else:
        print(_report_text(raw, result, residuals, checks), flush=True)
        logger.info("figure saved to %s", args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
