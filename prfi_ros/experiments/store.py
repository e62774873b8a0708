"""Append-only CSV files that survive interruption, and the run-settings sidecar.

A :class:`CsvStore` writes each finished row at once (append + flush), so an interrupted
run loses at most the rows being computed. :meth:`CsvStore.load` reads what is there,
dropping a last line cut short by the interruption, and rewrites the file cleanly;
:meth:`CsvStore.rewrite` puts the rows in a canonical order at the end of a run (through
a temporary file and a rename), so that two complete runs give the same file.

>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
>>> store = CsvStore(path, ("a", "b"))
>>> store.load()
[]
>>> store.append([{"a": "1", "b": "x"}])
>>> _ = path.open("a").write("2,")  # a line cut short
>>> store.load()
[{'a': '1', 'b': 'x'}]
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from prfi_ros.planning import ConfigError

Row = dict[str, str]


class CsvStore:
    """One CSV file with a fixed header ``columns``."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self._handle: Any = None

    def exists(self) -> bool:
        """Whether the file exists."""
        return self.path.is_file()

    def load(self) -> list[Row]:
        """Rows already in the file (complete ones only); the file is rewritten cleanly.

        A header other than ``columns`` is refused: the file was written by another layout.
        """
        if not self.exists():
            return []
        text = self.path.read_text(encoding="utf-8")
        lines = text.splitlines(keepends=True)
        if lines and not lines[-1].endswith("\n"):
            lines = lines[:-1]  # cut short by an interruption
        rows: list[Row] = []
        if lines:
            reader = csv.reader(lines)
            header = next(reader)
            if tuple(header) != self.columns:
                raise ConfigError(
                    "out",
                    f"{self.path} has columns {header}, expected {list(self.columns)}; "
                    "it was not written by this version: use another --out or --restart",
                )
            for values in reader:
                if len(values) != len(self.columns):
                    continue  # a damaged line; its row is recomputed
                rows.append(dict(zip(self.columns, values, strict=True)))
        self.rewrite(rows)
        return rows

    def append(self, rows: Iterable[Row]) -> None:
        """Append ``rows`` and flush them to the operating system."""
        if self._handle is None:
            new = not self.exists() or self.path.stat().st_size == 0
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._handle = self.path.open("a", newline="", encoding="utf-8")
            if new:
                csv.writer(self._handle, lineterminator="\n").writerow(self.columns)
        writer = csv.DictWriter(self._handle, self.columns, lineterminator="\n")
        writer.writerows(rows)
        self._handle.flush()

    def close(self) -> None:
        """Close the append handle (appending again reopens it)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def rewrite(self, rows: Iterable[Row], sort_key: Callable[[Row], Any] | None = None) -> None:
        """Replace the file with ``rows`` (sorted by ``sort_key`` if given), atomically."""
        self.close()
        rows = list(rows)
        if sort_key is not None:
            rows.sort(key=sort_key)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, self.columns, lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
        os.replace(tmp, self.path)

    def remove(self) -> None:
        """Delete the file if it exists."""
        self.close()
        self.path.unlink(missing_ok=True)


def read_sidecar(path: Path) -> dict[str, Any] | None:
    """The sidecar's content, or ``None`` if there is none; ConfigError if unreadable."""
    if not Path(path).is_file():
        return None
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ConfigError("out", f"{path} is not valid JSON ({exc}); use --restart") from exc
    if not isinstance(data, dict) or "settings" not in data:
        raise ConfigError("out", f"{path} is not a run-settings file; use --restart")
    return data


def write_sidecar(path: Path, settings: dict[str, Any], extent: dict[str, Any]) -> None:
    """Write the run settings (what must match to resume) and the extent, atomically."""
    tmp = Path(path).with_name(Path(path).name + ".tmp")
    tmp.write_text(
        json.dumps({"settings": settings, "extent": extent}, indent=2, sort_keys=True) + "\n",
        encoding="utf-8",
    )
    os.replace(tmp, path)


def settings_differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two settings mappings."""
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        name = f"{prefix}{key}"
        if isinstance(a, dict) and isinstance(b, dict):
            out += settings_differences(a, b, name + ".")
        elif a != b:
            out.append(name)
    return out


def rows_digest(rows: Iterable[Row], columns: Sequence[str], skip: Sequence[str] = ()) -> str:
    """SHA-256 of ``rows`` in their order over ``columns`` but ``skip`` (wall-clock times).

    Equal digests mean equal results: compare runs across machines without the files.
    """
    keep = [c for c in columns if c not in skip]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(keep)
    for r in rows:
        writer.writerow([r[c] for c in keep])
    return hashlib.sha256(buf.getvalue().encode("utf-8")).hexdigest()
