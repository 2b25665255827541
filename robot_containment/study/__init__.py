"""Studies: gain grids and random plant draws of a scenario, run point by point on Dask (or serially).

    from robot_containment.study import load_study, run_study
    report = run_study("paper-sim-robustness", out="studies/robustness", workers=2)

See `spec` for the study file format, `tasks` for the metric names and `runner` for the executors.
Importing this package does not import dask, pandas or matplotlib (they load when a study runs).
"""

from .spec import Study, load_study, parse_study, shipped_studies

__all__ = ["Study", "load_study", "parse_study", "run_study", "shipped_studies"]


def run_study(*args, **kwargs):  # thin lazy wrapper, see runner.run_study
    """Run a study; see `robot_containment.study.runner.run_study` (imported lazily)."""
    from .runner import run_study as _run_study

    return _run_study(*args, **kwargs)
