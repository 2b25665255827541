"""A study's output folder: one file per finished point, written atomically as it arrives.

Layout (every file here is written by the package; nothing else is ever touched):

    <out>/study.json            the marker: format, package version, study file text, files written
    <out>/points/<key>.json     one finished point (parameters, seed, metrics, status, error)
    <out>/results.parquet       the table, one row per point of the current study (results.csv on request)
    <out>/figures/*.png         metrics against parameters

A folder is accepted when it does not exist, is empty, or carries our `study.json`. A file the
package did not write (not listed in `study.json` with the digest of what was written, so a file
the user replaced or edited counts as theirs) is never overwritten or deleted.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import OutputError

FORMAT = "robot_containment-study/1"
POINT_FORMAT = "robot_containment-study-point/1"
MARKER = "study.json"
_POINT_FILE = re.compile(r"^[0-9a-f]{20}\.json$")
_TEMP_FILE = re.compile(r"^\..+\.tmp-\d+$")


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def atomic_write(path: Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary sibling and a rename: the file is whole or absent.

    Args:
        path: The destination.
        data: The bytes.
    """
    temp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(temp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temp, path)


class StudyStore:
    """The output folder of one study.

    Attributes:
        folder: The folder.
        points_dir: Where the point files are.
    """

    def __init__(self, folder: Path, study_name: str, study_text: str) -> None:
        """Open (or create) a study folder.

        Args:
            folder: The output folder.
            study_name: The study's name (recorded).
            study_text: The study file's text (recorded).

        Raises:
            OutputError: The path is a file, or a non-empty folder that is not a study folder of ours.
        """
        self.folder = Path(folder)
        self.points_dir = self.folder / "points"
        if self.folder.exists() and not self.folder.is_dir():
            raise OutputError(f"--out {self.folder} is a file; give a folder", key="--out", value=str(self.folder))
        marker = self.folder / MARKER
        self._files: dict[str, str] = {}  # relative path -> sha256 of what the package wrote
        if self.folder.is_dir() and any(self.folder.iterdir()):
            record = self._read_marker(marker)
            if record is None:
                raise OutputError(
                    f"--out {self.folder} is not empty and is not a study folder of robot_containment (no valid {MARKER}); "
                    "give a new or empty folder, or the folder of an earlier run of a study", key="--out", value=str(self.folder))
            files = record.get("files", {})
            self._files = dict(files) if isinstance(files, dict) else {}
        self.folder.mkdir(parents=True, exist_ok=True)
        self.points_dir.mkdir(exist_ok=True)
        self._clean_temporaries()
        self._study_name, self._study_text = study_name, study_text
        self._write_marker()

    @staticmethod
    def _read_marker(marker: Path) -> dict[str, Any] | None:
        try:
            record = json.loads(marker.read_text())
        except (OSError, ValueError):
            return None
        return record if isinstance(record, dict) and record.get("format") == FORMAT else None

    def _write_marker(self) -> None:
        record = {"format": FORMAT, "package_version": __version__, "study": self._study_name,
                  "study_file": self._study_text, "files": dict(sorted(self._files.items()))}
        atomic_write(self.folder / MARKER, (json.dumps(record, indent=2) + "\n").encode())

    def _clean_temporaries(self) -> None:
        """Remove the temporary files of an interrupted write (ours by their name pattern)."""
        for folder in (self.folder, self.points_dir, self.folder / "figures"):
            if folder.is_dir():
                for entry in folder.iterdir():
                    if entry.is_file() and _TEMP_FILE.match(entry.name):
                        entry.unlink()

    # ------------------------------------------------------------------ points
    def load(self) -> dict[str, dict[str, Any]]:
        """Every stored point.

        Returns:
            ``{key: record}``.

        Raises:
            OutputError: A point file is not ours or is damaged (names the file).
        """
        records = {}
        for entry in sorted(self.points_dir.iterdir()):
            if not _POINT_FILE.match(entry.name):
                continue
            try:
                record = json.loads(entry.read_text())
            except ValueError as exc:
                raise OutputError(f"{entry} is not a readable point record ({exc}); move it away and rerun to recompute it",
                                  key="--out", value=str(entry)) from exc
            if not isinstance(record, dict) or record.get("format") != POINT_FORMAT or record.get("key") != entry.stem:
                raise OutputError(f"{entry} is not a point record of robot_containment; move it away and rerun",
                                  key="--out", value=str(entry))
            records[entry.stem] = record
        return records

    def put(self, record: dict[str, Any]) -> Path:
        """Store one finished point atomically (replacing an earlier record of the same key).

        Args:
            record: With at least "key" and "metrics".

        Returns:
            The file written.
        """
        record = {"format": POINT_FORMAT, "package_version": __version__, **record}
        path = self.points_dir / f"{record['key']}.json"
        atomic_write(path, (json.dumps(record, indent=1) + "\n").encode())
        return path

    # ------------------------------------------------------------------ other outputs
    def writable(self, relative: str) -> Path:
        """The path of an output file the package may (over)write.

        Args:
            relative: Its path inside the folder, e.g. "results.parquet" or "figures/grid.png".

        Returns:
            The absolute path (its folder created).

        Raises:
            OutputError: The file exists but the package did not write it.
        """
        path = self.folder / relative
        if path.exists() and (relative not in self._files or _digest(path.read_bytes()) != self._files[relative]):
            raise OutputError(f"{path} exists and was not written by robot_containment; move it away (it is never "
                              "overwritten) and rerun: the points are stored", key="--out", value=str(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    def record_file(self, relative: str, data: bytes) -> None:
        """Note in `study.json` that the package writes `data` to `relative` (its digest).

        Args:
            relative: Its path inside the folder.
            data: The bytes about to be written.
        """
        digest = _digest(data)
        if self._files.get(relative) != digest:
            self._files[relative] = digest
            self._write_marker()

    def write_bytes(self, relative: str, data: bytes) -> Path:
        """Write an output file atomically after checking it is ours to write.

        Args:
            relative: Its path inside the folder.
            data: The bytes.

        Returns:
            The path written.
        """
        path = self.writable(relative)
        self.record_file(relative, data)
        atomic_write(path, data)
        return path
