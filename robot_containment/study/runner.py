"""Run a study: check it, skip the stored points, run the others (serially or on Dask), store each as it
arrives, then write the table and the figures.

Example::

    from robot_containment.study.runner import run_study
    report = run_study("paper-sim-robustness", out="studies/robustness", workers=2)
    report.table  # pandas DataFrame, one row per point

The points run on an executor (see `executors`): serially in this process, on a loopback-only
`LocalCluster`, or on a running Dask cluster. An interrupt (Ctrl-C, or SIGTERM) at any moment
keeps what is stored, and the message says what that is and that the same command resumes.
"""

from __future__ import annotations

import contextlib
import io
import json
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import StudyError
from ..results import interrupt_on_sigterm
from ..scenario.loading import shipped_scenarios
from .executors import DaskExecutor, Executor, SerialExecutor, check_address, client_security, reach_scheduler
from .points import Point, RobotInfo, expand, nominal_gain_lines, robot_layout, validate_points
from .progress import CheckProgress, StudyProgress
from .spec import Study, load_study
from .store import StudyStore
from .tasks import ALWAYS, PointTask, metric_names


# --------------------------------------------------------------------------- the study
@dataclass
class StudyReport:
    """What `run_study` did.

    Attributes:
        study: The study.
        out: The output folder.
        points: Every point of the study.
        stored_before: Points already stored when the run started (not recomputed).
        computed: Points computed in this run.
        failed: Points of the table with status "failed".
        table: The results table (pandas DataFrame), one row per point.
        files: The table and figure files written.
        dashboard: The cluster's dashboard address, or None.
        interrupted: Whether the run was stopped before every point finished.
        robots: The scenario's robots (names, links, joints).
    """

    study: Study
    out: Path
    points: list[Point]
    robots: list[RobotInfo] = field(default_factory=list)
    stored_before: int = 0
    computed: int = 0
    failed: int = 0
    table: Any = None
    files: list[Path] = field(default_factory=list)
    dashboard: str | None = None
    interrupted: bool = False


def prepare(study: Study | str | Path, stream: Any = None) -> tuple[Study, list[RobotInfo], list[Point]]:
    """Load a study, expand it and check every point (no task runs, nothing is written).

    Args:
        study: A `Study`, a shipped study name or a path.
        stream: Where the checks' progress goes (None: nowhere); its first line comes as soon as
            the study file is read.

    Returns:
        (study, robots, points).

    Raises:
        StudyError: The study file or one of its points is refused (names the key).
    """
    study = study if isinstance(study, Study) else load_study(study)
    if stream is not None:
        print(f"study '{study.name}' on scenario '{study.scenario_source}': checking its points against the scenario "
              "format", file=stream, flush=True)
    robots = robot_layout(study)
    _check_metrics(study, robots)
    points = expand(study, robots)
    progress = CheckProgress(0, stream, study.name) if stream is not None else None
    try:
        validate_points(study, points, robots, progress)
    finally:
        if progress is not None:
            progress.finish()
    return study, robots, points


def _check_metrics(study: Study, robots: list[RobotInfo]) -> None:
    """Refuse a `metrics` pattern that matches no metric of this scenario."""
    import fnmatch

    if study.metrics is None:
        return
    known = metric_names(robots)
    for pattern in study.metrics:
        if not any(fnmatch.fnmatchcase(name, pattern) or fnmatch.fnmatchcase(pattern, name) for name in known):
            from .tasks import ADAPTIVE_METRICS, FOLLOWER_METRICS, ROBOT_METRICS, TEAM_METRICS

            raise StudyError(f"{study.path}: metrics: '{pattern}' matches no metric; metrics are R.<name> for R in "
                             f"{[r.name for r in robots]} and <name> in {[*ROBOT_METRICS, 'error_at_<t>s']}, for followers "
                             f"also {list(FOLLOWER_METRICS)}, for adaptive robots {list(ADAPTIVE_METRICS)}, and "
                             f"{list(TEAM_METRICS)} (patterns like 'F.*' work)",
                             key="metrics", value=pattern)


def run_study(
    study: Study | str | Path,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    csv: bool = False,
    figures: bool = True,
    retry_failed: bool = False,
    replace: bool = False,
    stream: Any = None,
    on_executor: Callable[[Executor], None] | None = None,
) -> StudyReport:
    """Run (or resume) a study and write its table and figures.

    Args:
        study: A `Study`, a shipped study name or a path.
        out: Output folder (default studies/<study name>).
        workers: 0: serially in this process; N: a `LocalCluster` of N worker processes; None: one per core.
        scheduler: Address of a running Dask scheduler (instead of a local cluster).
        csv: Also write results.csv.
        figures: Write figures/.
        retry_failed: Recompute the points stored as failed.
        replace: Take over the folder of another study (its table and figures are removed, its points kept).
        stream: Where progress and messages go (default stderr).
        on_executor: Called with the executor once it runs (tests, dashboards).

    Returns:
        The `StudyReport` (`interrupted` after Ctrl-C or SIGTERM, with the stored points kept).

    Raises:
        StudyError: A bad study (before anything runs) or a refused cluster.
        OutputError: `out` is not a study folder of ours, is another study's (without `replace`), or
            another process is writing it (the message names its pid).
    """
    stream = stream if stream is not None else sys.stderr
    if workers is not None and scheduler is not None:
        raise StudyError("give either --workers or --scheduler, not both", key="--workers", value=workers)
    if workers is not None and workers < 0:
        raise StudyError(f"--workers {workers}: give 0 (serial, in process) or a positive number", key="--workers", value=workers)
    if scheduler is not None:  # refused before the checks of the points, which can take a while
        check_address(scheduler)
        reach_scheduler(scheduler, client_security(scheduler))
    study = study if isinstance(study, Study) else load_study(study)
    folder = Path(out) if out is not None else Path("studies") / study.name
    # the folder is checked and locked before the points are, which can take a while
    with StudyStore(folder, study.name, study.text, replace=replace) as store:  # holds the writer lock of `folder`
        study, robots, points = prepare(study, stream)
        return _run_stored(study, robots, points, store, folder, workers=workers, scheduler=scheduler, csv=csv,
                           figures=figures, retry_failed=retry_failed, stream=stream, on_executor=on_executor)


def _run_stored(study: Study, robots: list[RobotInfo], points: list[Point], store: StudyStore, folder: Path, *,
                workers: int | None, scheduler: str | None, csv: bool, figures: bool, retry_failed: bool, stream: Any,
                on_executor: Callable[[Executor], None] | None) -> StudyReport:
    """`run_study` once its folder is open and locked."""
    for line in store.recovered:
        print(f"note: {line}", file=stream)
    if store.replaced is not None:
        print(f"note: {folder} held the study '{store.replaced}': its table and figures are replaced, its stored points "
              "kept", file=stream)
    stored = store.load()
    todo = [p for p in points if p.key not in stored or (retry_failed and stored[p.key]["metrics"].get("status") != "ok")]
    report = StudyReport(study, folder, points, robots, stored_before=len(points) - len(todo))
    print(f"study '{study.name}': {len(points)} points on scenario '{study.scenario_source}'; "
          f"{report.stored_before} stored in {folder}, {len(todo)} to compute", file=stream)
    for line in nominal_gain_lines(study, robots):
        print(f"  {line}", file=stream)
    # SIGTERM stops the run like Ctrl-C (what is stored is kept), unless the caller handles it
    # (the robot-containment command does, with the same `interrupt_on_sigterm`)
    default = signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    with interrupt_on_sigterm() if default else contextlib.nullcontext():
        try:
            if todo:
                _compute(study, todo, store, stored, report, workers, scheduler, stream, on_executor)
            report.table = build_table(study, points, stored, robots)  # the records loaded above and those put since
            report.failed = int((report.table["status"] != "ok").sum())
            report.files += write_table(store, report.table, csv)
            if figures:
                from .figures import write_figures

                report.files += write_figures(store, report.table, study, robots)
        except KeyboardInterrupt:
            report.interrupted = True
            print(f"\n{_interrupted(report, stored, figures)}", file=stream)
    return report


def _compute(study: Study, todo: list[Point], store: StudyStore, stored: dict[str, dict[str, Any]],
             report: StudyReport, workers: int | None, scheduler: str | None, stream: Any,
             on_executor: Callable[[Executor], None] | None) -> None:
    """Run the points `todo` on an executor, storing each as it finishes (into `store` and `stored`)."""
    by_key = {p.key: p for p in todo}
    shipped = study.scenario_source if study.scenario_source in shipped_scenarios() else ""
    tasks = [PointTask(p.key, study.scenario_table, str(study.scenario_path), tuple(study.overrides.items()),
                       tuple(p.params.items()), shipped_name=shipped) for p in todo]
    executor: Executor | None = None
    try:
        executor = SerialExecutor() if workers == 0 and scheduler is None else DaskExecutor(workers, scheduler)
        report.dashboard = executor.dashboard
        if executor.dashboard:
            print(f"dask dashboard: {executor.dashboard}", file=stream, flush=True)
        if on_executor is not None:
            on_executor(executor)
        progress = StudyProgress(len(todo), stream, study.name)
        for result in executor.run(tasks):
            record = _record(study, by_key[result["key"]], result["metrics"])
            store.put(record)
            stored[record["key"]] = record
            report.computed += 1
            progress.update(result["metrics"].get("status") != "ok")
    finally:
        if executor is not None:
            executor.close()


def _interrupted(report: StudyReport, stored: dict[str, dict[str, Any]], figures: bool) -> str:
    """What an interrupt leaves: the points stored, the table and figures written, and how to go on."""
    have, total = sum(p.key in stored for p in report.points), len(report.points)
    if have < total:
        return (f"interrupted: {have} of {total} points are stored in {report.out}; rerun the same command to compute "
                "the rest")
    table = bool(report.files)  # write_table's files come first
    missing = [what for what, needed in (("the table", not table), ("the figures", figures)) if needed]
    kept = f"all {total} points{' and the table' if table else ''} are stored in {report.out}"
    go_on = f"rerun the same command to write {' and '.join(missing)} (no point is computed again)" if missing else \
        "nothing is missing"
    return f"interrupted: {kept}; {go_on}"


def _record(study: Study, point: Point, metrics: dict[str, Any]) -> dict[str, Any]:
    return {"key": point.key, "study": study.name, "index": point.index, "kind": point.kind, "sample": point.sample,
            "seed": point.seed, "params": point.params, "metrics": metrics}


# --------------------------------------------------------------------------- the table
def param_columns(params: dict[str, Any]) -> dict[str, Any]:
    """Table columns of a point's parameters: lists become one column per entry (``key[i]``), tables JSON.

    Args:
        params: The point's parameters.

    Returns:
        ``{column: value}``.
    """
    out: dict[str, Any] = {}
    for key, value in params.items():
        if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            out.update({f"{key}[{i}]": v for i, v in enumerate(value)})
        elif isinstance(value, (list, dict)):
            out[key] = json.dumps(value)
        else:
            out[key] = value
    return out


def build_table(study: Study, points: list[Point], records: dict[str, dict[str, Any]], robots: list[RobotInfo]) -> Any:
    """One row per stored point of the study, in point order: ids, parameters, seed, metrics.

    Args:
        study: The study (its `metrics` patterns select the metric columns).
        points: The study's points.
        records: Stored records by key.
        robots: The robots (unused names are not invented).

    Returns:
        A pandas DataFrame.
    """
    import fnmatch

    import pandas as pd

    rows = []
    for point in points:
        record = records.get(point.key)
        if record is None:
            continue
        row: dict[str, Any] = {"point": point.index, "kind": point.kind,
                               "sample": -1 if point.sample is None else point.sample,
                               "seed": -1 if point.seed is None else point.seed, "key": point.key}
        row.update({f"param:{k}": v for k, v in param_columns(point.params).items()})
        metrics = record["metrics"]
        if study.metrics is not None:
            metrics = {k: v for k, v in metrics.items()
                       if k in ALWAYS or any(fnmatch.fnmatchcase(k, pattern) for pattern in study.metrics)}
        row.update(metrics)
        rows.append(row)
    table = pd.DataFrame(rows)
    for name in ALWAYS:
        if name not in table:
            table[name] = pd.Series(dtype=object if name in ("status", "error", "warnings") else float)
    return table


def write_table(store: StudyStore, table: Any, csv: bool) -> list[Path]:
    """Write results.parquet (and results.csv) atomically.

    Args:
        store: The output folder.
        table: From `build_table`.
        csv: Also write CSV.

    Returns:
        The files written.
    """
    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False)
    files = [store.write_bytes("results.parquet", buffer.getvalue())]
    if csv:
        files.append(store.write_bytes("results.csv", table.to_csv(index=False).encode()))
    return files
