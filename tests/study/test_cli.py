"""The study command: exit codes, messages, the sub-command hook for the main `robot-containment` parser."""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from robot_containment.study import cli

from .helpers import GRID_4, write_study


def test_add_parser_registers_study_with_its_handler(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser(prog="robot-containment")
    sub = parser.add_subparsers(dest="command", required=True)
    cli.add_parser(sub)
    args = parser.parse_args(["study", "x.toml", "--workers", "0", "--out", "o", "--csv"])
    assert args.handler is cli.run and args.workers == 0 and args.out == "o" and args.csv and args.scheduler is None


def test_main_runs_resumes_and_reports(tmp_path: Path, capsys) -> None:
    path = write_study(tmp_path, GRID_4)
    out = tmp_path / "out"
    assert cli.main([str(path), "--workers", "0", "--out", str(out), "--csv", "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert "4 points in" in printed and "4 ok, 0 failed (4 computed now, 0 stored before)" in printed
    assert len(pd.read_parquet(out / "results.parquet")) == 4 and (out / "results.csv").is_file()
    assert cli.main([str(path), "--workers", "0", "--out", str(out), "--no-figures"]) == 0
    assert "(0 computed now, 4 stored before)" in capsys.readouterr().out


def test_main_refuses_a_bad_study_with_status_2_naming_the_key(tmp_path: Path, capsys) -> None:
    path = write_study(tmp_path, '[grid]\n"follower.stiffness" = [1.0]\n')
    assert cli.main([str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "grid.follower.stiffness" in err and "unknown key" in err
    assert not (tmp_path / "out").exists()


def test_failed_points_give_status_1_and_their_message(tmp_path: Path, capsys) -> None:
    path = write_study(tmp_path, '[overrides]\nduration = 0.1\n[grid]\ndt = [0.001, 0.05]\n')  # dt = 0.05 s diverges at t = 0.1 s
    assert cli.main([str(path), "--workers", "0", "--out", str(tmp_path / "out"), "--no-figures"]) == 1
    captured = capsys.readouterr()
    assert "1 ok, 1 failed" in captured.out and "point 1 failed: DivergenceError" in captured.err


def test_dry_run_lists_points_and_runs_nothing(tmp_path: Path, capsys) -> None:
    path = write_study(tmp_path, GRID_4)
    assert cli.main([str(path), "--dry-run", "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out
    assert "4 points" in printed and '{"follower.sigma": 2.0, "follower.phi": 1.0}' in printed
    assert not (tmp_path / "out").exists()
