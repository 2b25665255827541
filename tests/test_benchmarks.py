"""The benchmark runs on a tiny budget and reports what issue 6 asks (no timing is asserted)."""

import json
import subprocess
import sys

from conftest import REPO


def test_benchmark_runs_and_reports(tmp_path):
    out = tmp_path / "bench.json"
    subprocess.run([sys.executable, str(REPO / "benchmarks" / "run.py"), "--quick", "--out", str(out)], check=True,
                   capture_output=True, timeout=600)
    report = json.loads(out.read_text())
    assert {"machine", "steps", "simulation", "scaling"} <= set(report)
    for row in report["steps"]:
        assert row["floor"]["median_us"] > 0 and row["ours"]["median_us"] > 0
        assert row["ratio_to_floor"] == row["ours"]["median_us"] / row["floor"]["median_us"]
        # speed may not change the numbers: same torques as the explicit formulas
        assert row["max_rel_difference_to_straightforward"] < 1e-11
    assert set(report["scaling"]["step_us_per_leader_count"]) == {"1", "2", "4", "8", "16"}
    compared = subprocess.run([sys.executable, str(REPO / "benchmarks" / "compare.py"), str(out), str(out)],
                              check=True, capture_output=True, text=True)
    assert "planar-3" in compared.stdout
