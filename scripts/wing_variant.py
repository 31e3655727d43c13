"""Write a variant of the wing with another weathercock stability Cn_beta, for a what-if.

The book's Zagi (Beard & McLain Table E.2) has Cn_beta = -0.0004: with the elevons' adverse yaw
(Cn_dA = -0.00328) the roll angle's transfer function from the aileron gets a right-half-plane
zero, and no roll cascade of PX4's structure can bank it (docs/px4-baseline.md). This writes the
same wing, every other number its own, with ``--cn-beta`` instead, as an airframe folder (its
JSBSim model, rotor and propeller table, and a two-line registration) that the commands fly
with ``FLIGHTNODE_AIRFRAME_PATH`` pointing at its parent:

    python scripts/wing_variant.py --cn-beta 0.02 --out /tmp/variants
    FLIGHTNODE_AIRFRAME_PATH=/tmp/variants flightnode design --airframe wing_cnb --law px4-default
    FLIGHTNODE_AIRFRAME_PATH=/tmp/variants flightnode tune --airframe wing_cnb --law px4 --write
    FLIGHTNODE_AIRFRAME_PATH=/tmp/variants flightnode compare --airframe wing_cnb --seeds 20

The value is a what-if, not a fact of the Zagi: no source gives its Cn_beta with its winglets.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

WING = Path(__file__).resolve().parents[1] / "aircraft" / "wing"
PRINTED = "<product> <value> -0.00040 </value> <property> aero/beta-rad </property> </product>"
REGISTRATION = '''"""The flying wing with Cn_beta = {cn_beta} instead of the book's -0.0004 (a what-if,
written by scripts/wing_variant.py)."""
from pathlib import Path

from aircraft.wing.airframe import flying_wing

AIRFRAME = flying_wing(Path(__file__).resolve().parent)
'''


def write_variant(out: Path, name: str, cn_beta: float) -> Path:
    """The folder ``out/name``: the wing's model with ``cn_beta``, its data, a registration."""
    xml = (WING / "wing.xml").read_text()
    if xml.count(PRINTED) != 1:
        raise SystemExit(f"{WING / 'wing.xml'}: the yawing moment's Cn_beta term is not where it was")
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.xml").write_text(
        xml.replace(PRINTED, PRINTED.replace("-0.00040", f"{cn_beta:.6g}")))
    for data in ("rotor.xml", "apc_8x6e_per3.csv"):
        shutil.copy(WING / data, folder / data)
    (folder / "airframe.py").write_text(REGISTRATION.format(cn_beta=f"{cn_beta:g}"))
    return folder


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cn-beta", type=float, required=True, help="the variant's Cn_beta (1/rad)")
    p.add_argument("--out", type=Path, required=True, help="the folder to write the airframe in")
    p.add_argument("--name", default="wing_cnb", help="the airframe's name (default wing_cnb)")
    args = p.parse_args(argv)
    if not math.isfinite(args.cn_beta):
        p.error("--cn-beta must be a number")
    folder = write_variant(args.out, args.name, args.cn_beta)
    print(f"airframe {args.name} written to {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
