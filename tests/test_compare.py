"""``flightnode compare``: the table of the laws side by side is made by a command, over the
same seeds for every law, and says what flew."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


@pytest.fixture(scope="module")
def summary() -> dict:
    out = subprocess.run([sys.executable, "-m", "flightnode.cli", "compare", "--seeds", "2",
                          "--first-seed", "5", "--json"], cwd=ROOT, env=ENV, capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_every_law_flew_every_scenario_on_the_same_seeds(summary):
    assert summary["labels"] == ["ours", "px4", "px4 + pitot"]
    assert summary["scenarios"] == ["steps", "gusts", "paper"]
    assert summary["seeds"] == [5, 6]
    assert summary["command"] == "flightnode compare --airframe wing --seeds 2 --first-seed 5 --scenarios steps,gusts,paper"
    for label in summary["labels"]:
        for s in summary["scenarios"]:
            f = summary["failures"][label][s]
            assert f["flights"] == 2 and f["diverged"] == 0   # all completed
    metrics = {(m["scenario"], m["metric"]) for m in summary["metrics"]}
    for wanted in (("steps", "settling time of phi (mean of its steps)"), ("steps", "overshoot of u (max of its steps)"),
                   ("steps", "steady |e_gamma| (max over segments)"), ("gusts", "RMS e_phi in turbulence"),
                   ("gusts", "bank excursion, max |phi|"), ("gusts", "alpha excursion, max alpha"),
                   ("steps", "RMS elevon rate"), ("gusts", "battery energy")):
        assert wanted in metrics
    for m in summary["metrics"]:
        assert set(m["values"]) == set(summary["labels"])
        for v in m["values"].values():
            assert v["n"] in (0, 1, 2) and (v["n"] == 0 or v["median"] <= v["p90"] + 1e-12)


def test_what_the_table_shows(summary):
    """Ours holds every claim of steps and gusts; the baseline fails the bank's (it cannot bank
    this wing, controller/wing/px4_analysis.py); the table renders as text and as Markdown."""
    from controller.wing.comparison import comparison_text
    f = summary["failures"]
    assert f["ours"]["steps"]["failed"] == f["ours"]["gusts"]["failed"] == 0
    assert f["px4"]["steps"]["failed"] == 2 and "steady |e_phi|" in f["px4"]["steps"]["claims_failed"]
    text = comparison_text(summary)
    markdown = comparison_text(summary, markdown=True)
    assert "px4 + pitot" in text and "made by: flightnode compare" in text
    rows = [line for line in markdown.splitlines() if line.startswith("| ")]
    assert len(rows) == 1 + len(summary["metrics"]) + len(summary["scenarios"])
    assert all(row.count(" | ") == 5 for row in rows)
