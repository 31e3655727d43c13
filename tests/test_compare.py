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


def _compare(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flightnode.cli", "compare", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("compare") / "reports.jsonl"


@pytest.fixture(scope="module")
def summary(reports) -> dict:
    out = _compare("--seeds", "2", "--first-seed", "5", "--json", "--reports", str(reports))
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


def test_both_laws_fly_the_claims_that_apply_to_them(summary):
    """Ours holds every claim of every scenario. No claim on phi applies to the baseline (it
    cannot bank this wing: the roll channel's right-half-plane zero, controller/wing/px4_analysis.py),
    and it fails them; of the others it holds, in gusts, every one (bank below 60 deg, RMS e_u)
    and, in steps, every one but the settling of u after the 5 m/s step (TECS's integrators
    take about 12.5 s to bring the airspeed into the 2 % band, the claim allows 12); in paper it
    fails two that apply, gamma held at its limit and the final e_u: TECS's climb limit
    FW_T_CLMB_MAX is a constant of the trim airspeed, where ours takes the thrust-limited slope
    at its airspeed from the model."""
    from controller.wing.comparison import applies
    f = summary["failures"]
    assert all(f["ours"][s]["failed"] == 0 for s in summary["scenarios"])
    for label in ("px4", "px4 + pitot"):
        assert all(f[label][s]["failed"] == 2 for s in summary["scenarios"])
        assert f[label]["gusts"]["failed_applying"] == 0
        assert {k for k in f[label]["steps"]["claims_failed"] if applies("px4", k)} <= {
            "u settles in the 2 % band (1 = yes)"}
        assert {"steady |e_phi|", "RMS e_phi in turbulence (rad)"} <= {*f[label]["steps"]["claims_failed"],
                                                                       *f[label]["gusts"]["claims_failed"]}
        paper = {k for k in f[label]["paper"]["claims_failed"] if applies("px4", k)}
        assert paper == {"gamma held at its limit: |gamma - limit| (rad)", "final steady |e_u| (m/s)"}


def test_the_table_renders_as_text_and_markdown(summary):
    from controller.wing.comparison import comparison_text
    assert summary["laws"] == {"ours": "ours", "px4": "px4", "px4 + pitot": "px4"}
    text = comparison_text(summary)
    markdown = comparison_text(summary, markdown=True)
    assert "px4 + pitot" in text and "made by: flightnode compare" in text
    assert "final steady |e_phi| (rad)* (2)" in text   # marked: not a claim the baseline could meet
    rows = [line for line in markdown.splitlines() if line.startswith("| ")]
    assert len(rows) == 1 + len(summary["metrics"]) + len(summary["scenarios"])
    assert all(row.count(" | ") == 5 for row in rows)


def test_the_reports_kept_give_the_table_back_whole_or_cut_short(summary, reports, tmp_path):
    """``--reports`` keeps each flight as it comes, seed by seed; ``--from`` makes the same
    table of them without flying, and of a run cut short, the seeds every law flew in full."""
    again = _compare("--from", str(reports), "--first-seed", "5", "--json")
    assert again.returncode == 0, again.stderr
    back = json.loads(again.stdout)
    assert json.dumps([back["metrics"], back["failures"]]) == json.dumps([summary["metrics"], summary["failures"]])
    assert back["seeds"] == [5, 6]
    assert back["command"].startswith(summary["command"] + "; read back by flightnode compare --from")
    lines = reports.read_text().splitlines()
    assert len(lines) == 1 + 2 * 3 * 3 and [json.loads(x)["seed"] for x in lines[1:]] == [5] * 9 + [6] * 9
    cut = tmp_path / "cut.jsonl"
    cut.write_text("\n".join(lines[:-1]) + "\n")
    short = json.loads(_compare("--from", str(cut), "--first-seed", "5", "--json").stdout)
    assert short["seeds"] == [5, 5] and all(m["values"]["ours"]["n"] <= 1 for m in short["metrics"])
    cut.write_text("{}\n")
    bad = _compare("--from", str(cut))
    assert bad.returncode == 2 and "is not a record of flightnode compare --reports" in bad.stderr
