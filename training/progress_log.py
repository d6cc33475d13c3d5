"""``progress.csv`` that survives kills and resumes: rows are appended, never rewritten.

SB3's own CSV writer opens the file with ``"w+"`` (a resumed run loses every row before
it) and rewrites it in place whenever a new column appears (a kill then can cut it
short). :class:`AppendingCSVOutputFormat` instead keeps the rows already there
(``append=True``), appends each new row (opening and closing the file each time), and when a new column appears
rewrites the file under a temporary name and renames it into place
(:mod:`training.atomic_files`). A last line a killed process left half-written is
dropped when the file is opened again.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from stable_baselines3.common.logger import (
    KVWriter,
    Logger,
    filter_excluded_keys,
    make_output_format,
)

from .atomic_files import write_text


def _read_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """(header, rows) of a CSV file, without a last line that has no newline (half
    written); ([], []) for a missing or empty file."""
    if not path.is_file():
        return [], []
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
    lines = list(csv.reader(io.StringIO(text)))
    if not lines:
        return [], []
    return lines[0], lines[1:]


def _csv_text(header: list[str], rows: list[list[str]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow(row + [""] * (len(header) - len(row)))
    return out.getvalue()


class AppendingCSVOutputFormat(KVWriter):
    """SB3 logger output to a CSV file, one row per ``dump`` (module docstring).

    ``append``: keep the rows the file has (a resumed run); False starts a new file.
    """

    def __init__(self, filename: str | Path, append: bool = False) -> None:
        self.path = Path(filename)
        header, rows = _read_rows(self.path) if append else ([], [])
        self.keys: list[str] = header
        write_text(self.path, _csv_text(header, rows) if header else "")

    def write(self, key_values: dict[str, Any], key_excluded: dict[str, tuple[str, ...]],
              step: int = 0) -> None:
        values = filter_excluded_keys(key_values, key_excluded, "csv")
        extra = sorted(set(values) - set(self.keys))
        if extra:  # a new column: the whole file again, under a new name, then renamed
            header, rows = _read_rows(self.path)
            self.keys = header + extra
            write_text(self.path, _csv_text(self.keys, rows))
        row = ["" if values.get(k) is None else str(values[k]) for k in self.keys]
        with open(self.path, "a", encoding="utf-8", newline="") as handle:  # one row, whole
            csv.writer(handle, lineterminator="\n").writerow(row)

    def close(self) -> None:
        """Nothing to close: every row is written with its own open and close."""


def make_logger(folder: str | Path, formats: tuple[str, ...] | list[str],
                append: bool = False) -> Logger:
    """An SB3 Logger writing ``formats`` (``"csv"``, ``"tensorboard"``, ``"stdout"``, ...)
    into ``folder``; its CSV is :class:`AppendingCSVOutputFormat` (``append``: keep the
    rows of the ``progress.csv`` there)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    outputs: list[KVWriter] = []
    for name in formats:
        if name == "csv":
            outputs.append(AppendingCSVOutputFormat(folder / "progress.csv", append=append))
        else:
            outputs.append(make_output_format(name, str(folder)))
    return Logger(str(folder), outputs)
