"""The sweep's database: one row per run, keyed so that a sweep resumes where it stopped."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from ..errors import ScenarioError
from .spec import Run


def _cell(value):
    """A parameter's value in a flat table: as it is, or as JSON for a table or a list."""
    return json.dumps(value) if isinstance(value, (dict, list)) else value


class Results:
    """The sweep's SQLite database: one row per finished run, committed with its batch. Opened
    with a sweep's ``keys``, it shows that sweep's runs only (a DIR may hold runs of older
    sweeps, or of the same sweep before its base or dqmr changed), in the order of ``keys`` (the
    sweep's own)."""

    def __init__(self, file: Path, keys: list[str] | None = None):
        self.file = file
        self.keys = None if keys is None else {k: i for i, k in enumerate(keys)}
        #: Runs flown by the last :func:`run` (the others were in the database already).
        self.flown = 0
        try:
            self.db = sqlite3.connect(file)
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS runs (key TEXT PRIMARY KEY, controller TEXT, params TEXT, status TEXT, "
                "error TEXT, metrics TEXT, seconds REAL, provenance TEXT)"
            )
            # Databases of older sweeps have no provenance column.
            if "provenance" not in [c[1] for c in self.db.execute("PRAGMA table_info(runs)")]:
                self.db.execute("ALTER TABLE runs ADD COLUMN provenance TEXT")
            self.db.commit()
            self.db.execute("SELECT key, controller, params, status, error, metrics, seconds FROM runs LIMIT 1").fetchall()
        except sqlite3.DatabaseError as err:
            raise ValueError(
                f"{file}: not a readable sweep database ({err}); it was left as it is: move it away, or give another --out"
            ) from None

    def _read(self, query: str) -> list[tuple]:
        """The rows of ``query``; a database damaged past the check at opening is named."""
        try:
            return self.db.execute(query).fetchall()
        except sqlite3.DatabaseError as err:
            raise ScenarioError(
                f"{self.file}: the sweep database is damaged ({err}); move it away, or give another --out"
            ) from None

    def done(self) -> set[str]:
        return {k for (k,) in self._read("SELECT key FROM runs")}

    def add(self, run: Run, result: dict, origin: dict, commit: bool = True) -> None:
        """Stores a finished run with its provenance (dqmr's version and build, the whole
        scenario, the seed, the plant); ``commit=False`` leaves it to the next commit."""
        self.db.execute(
            "INSERT OR REPLACE INTO runs (key, controller, params, status, error, metrics, seconds, provenance) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (
                run.key,
                run.controller,
                json.dumps(run.params),
                result["status"],
                result["error"],
                json.dumps(result["metrics"]),
                result["seconds"],
                json.dumps(origin),
            ),
        )
        if commit:
            self.db.commit()

    def rows(self) -> list[dict]:
        """The runs stored: of this sweep only, when the database was opened with its keys."""
        out = []
        for key, controller, params, status, error, metrics, seconds in self._read(
            "SELECT key, controller, params, status, error, metrics, seconds FROM runs ORDER BY key"
        ):
            if self.keys is None or key in self.keys:
                row = {"key": key, "controller": controller, "status": status, "error": error, "seconds": seconds}
                for column, text, kinds in (("params", params, dict), ("metrics", metrics, (dict, type(None)))):
                    try:
                        row[column] = json.loads(text)
                        if not isinstance(row[column], kinds):
                            raise ValueError(f"{type(row[column]).__name__}, where a JSON object was expected")
                    except (TypeError, ValueError) as err:
                        raise ScenarioError(
                            f"{self.file}: run {key} ({controller}): {column} = {str(text)[:40]!r} is not what a sweep "
                            f"stores ({err}); delete that row, or move the database away, to fly the run again"
                        ) from None
                out.append(row)
        return out if self.keys is None else sorted(out, key=lambda r: self.keys[r["key"]])

    def table(self) -> tuple[list[str], list[list]]:
        """One flat row per run: key, controller, each parameter, status, error, seconds, metrics."""
        rows = self.rows()
        params = sorted({p for r in rows for p in r["params"]})
        metrics = sorted({m for r in rows if r["metrics"] for m in r["metrics"] if m != "error"})
        header = ["key", "controller", *params, "status", "error", "seconds", *metrics]
        body = [
            [
                r["key"],
                r["controller"],
                *(_cell(r["params"].get(p)) for p in params),
                r["status"],
                r["error"],
                r["seconds"],
                *((r["metrics"] or {}).get(k) for k in metrics),
            ]
            for r in rows
        ]
        return header, body

    def export_csv(self, file: Path) -> None:
        """The table as CSV, a swept table or list as its JSON."""
        import csv

        header, body = self.table()
        with file.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows([["" if v is None else v for v in row] for row in body])

    def export_parquet(self, file: Path) -> None:
        """The same table as Parquet (needs pyarrow, in the ``sweep`` extra)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        header, body = self.table()
        pq.write_table(pa.table({h: [row[i] for row in body] for i, h in enumerate(header)}), file)
