"""The grid figure says where a metric has no value (a follower never within 1 mm of the hull)
instead of leaving a blank panel on an axis of its own (from a stranger's trial: +-0.04 s around 0)."""

from __future__ import annotations

import math

import pandas as pd

from robot_containment.study.figures import _grid_figure


def test_a_metric_without_values_says_never_over_the_grids_own_axis() -> None:
    rows = pd.DataFrame({"param:follower.adaptation.gamma": [0.5, 2.0, 4.0],
                         "F.within_1mm_of_hull_from_s": [math.nan] * 3,
                         "F.error_rms_second_half": [3e-3, math.nan, 1e-3]})
    fig = _grid_figure(rows, ["follower.adaptation.gamma"], [("F.within_1mm_of_hull_from_s", "within"),
                                                              ("F.error_rms_second_half", "error")])
    within, error = fig.axes[:2]
    assert [t.get_text() for t in within.texts] == ["never at any grid value"]
    low, high = within.get_xlim()
    assert low < 0.5 and high > 4.0 and high - low < 5.0
    assert within.get_xlabel().endswith("(never at 0.5, 2, 4)")
    assert len(error.texts) == 0 and error.get_xlabel().endswith("(no value at 2)")
