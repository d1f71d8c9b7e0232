"""CSV logs (`train.csv`, `eval.csv`) with the course's column names, JSON records of a run, and the check that
their directories can be written."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path


class CsvLog:
    """Appends rows with fixed columns (a row's missing keys stay blank; unknown keys are an error, not lost)."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = path
        self._columns = columns
        if not path.exists():
            with path.open("w", newline="") as f:
                csv.writer(f).writerow(columns)

    def write(self, row: dict) -> None:
        unknown = set(row) - set(self._columns)
        if unknown:
            raise KeyError(f"{self.path}: unknown columns {sorted(unknown)}.")
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, self._columns, restval="").writerow(row)

    def truncate_after(self, step: int) -> None:
        """Drop rows logged after `step` (they are redone when a run resumes from the checkpoint at `step`)."""
        if not self.path.exists():
            return
        kept = [r for r in read_rows(self.path) if int(float(r["step"])) <= step]
        with self.path.open("w", newline="") as f:
            writer = csv.DictWriter(f, self._columns)
            writer.writeheader()
            writer.writerows(kept)

    def rows(self) -> list[dict]:
        return read_rows(self.path)


def read_rows(path: Path) -> list[dict]:
    """A CSV log's rows as dicts; none for a log not written yet (reading never creates the file)."""
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def write_json(path: Path, value: dict) -> None:
    path.write_text(json.dumps(value, indent=2, sort_keys=True, default=str))


def check_writable(path: Path, fix: str) -> None:
    """Refuse, in one line ending in `fix`, a directory that cannot be made or written: checked on its nearest
    existing ancestor before any work, so that a bad directory is not found by a PermissionError after a long
    dataset load."""
    existing = Path(path).absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{path} cannot be made: {existing} is a file, not a directory; {fix}.")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{path} cannot be written: no write permission in {existing}; {fix}.")
