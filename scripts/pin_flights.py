"""Write the pinned flight reports of tests/test_pinned.py (tests/data/baseline/*.json).

Each is the report of ``flightnode fly --airframe wing --scenario S --seed 0 --json``, in
process (``inproc-S.json``: paper, steps, gusts, sensitivity) and over MAVLink (``mav-S.json``:
paper, steps, gusts). Pinning is deliberate: run this only when a change of the figures is
meant, and say in tests/data/baseline/README.md why and what moved.

    python scripts/pin_flights.py                 # fly all seven and write them
    python scripts/pin_flights.py --new-keys      # keep every pinned figure; add only the keys
                                                  # a report has gained (refused if any pinned
                                                  # figure moved beyond 1e-9)
    python scripts/pin_flights.py --check         # exit 1 if a pinned report differs
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = ROOT / "tests" / "data" / "baseline"
FLIGHTS = ([(f"inproc-{s}.json", ("--scenario", s, "--in-process"))
            for s in ("paper", "steps", "gusts", "sensitivity")]
           + [(f"mav-{s}.json", ("--scenario", s)) for s in ("paper", "steps", "gusts")])


def fly(args: tuple[str, ...]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, "-m", "flightnode.cli", "fly", "--airframe", "wing",
                          "--seed", "0", "--json", *args], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=600)
    if not out.stdout.strip():
        raise SystemExit(f"flightnode fly {' '.join(args)} failed:\n{out.stderr}")
    return json.loads(out.stdout)


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT / "tests"))
    from test_pinned import differences   # the very comparison the test makes

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--new-keys", action="store_true")
    mode.add_argument("--check", action="store_true")
    args = p.parse_args(argv)
    failed = False
    for name, flight in FLIGHTS:
        path = BASELINE / name
        report = fly(flight)
        if args.check or args.new_keys:
            pinned = json.loads(path.read_text())
            moved = differences({k: report[k] for k in pinned if k in report}, pinned)
            if args.check and (moved or set(report) != set(pinned)):
                print(f"{name}: differs: {moved or sorted(set(report) ^ set(pinned))}")
                failed = True
                continue
            if moved:
                raise SystemExit(f"{name}: pinned figures moved, not adding keys: {moved[:5]}")
            report = {**pinned, **{k: v for k, v in report.items() if k not in pinned}}
        if not args.check:
            path.write_text(json.dumps(report) + "\n")
            print(f"{name}: written")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
