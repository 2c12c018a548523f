"""The results table of a batch: its columns, ``results.csv`` appended a row at a time and
``results.parquet`` rewritten from it."""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path

from .errors import InputError

STAGES = ("shape", "couples", "setup", "ik", "ranking", "motion")

# The results table: (column, type), type one of str, float, int, bool.
COLUMNS = (
    ("row", str), ("object", str), ("scene", str), ("scale", float), ("orientation", int),
    ("roll_deg", float), ("pitch_deg", float), ("yaw_deg", float), ("robot", str), ("motion", bool),
    ("exit", int), ("reason_class", str), ("error", str), ("best_index", int), ("best_score", float),
    ("theta_6_deg", float), ("difference_deg", float), ("friction_cone_deg", float),
    ("candidates", int), ("fitting", int), ("feasible", int), ("verified", str), ("check", str),
    ("plan_s", float), *((f"{s}_s", float) for s in STAGES), ("verify_s", float), ("wall_s", float),
    ("cpu_s", float), ("plan_file", str), ("worker", str), ("started", float), ("key", str),
)  # fmt: skip
NAMES = tuple(name for name, _ in COLUMNS)
# Columns that describe the run, not the answer: they differ between executors and runs.
RUN_COLUMNS = ("plan_s", *(f"{s}_s" for s in STAGES), "verify_s", "wall_s", "cpu_s", "worker", "started")


class BatchError(InputError):
    """The output folder cannot be used for this batch."""


# -- the table -------------------------------------------------------------------------------
def _cell(value) -> str:
    return "" if value is None else repr(value) if isinstance(value, float) else str(value)


def _value(text: str, kind):
    if text == "":
        return None
    if kind is bool:
        return text == "True"
    return kind(text)


class Journal:
    """The results table of one output folder: ``results.csv`` appended a row at a time
    (flushed and synced), ``results.parquet`` rewritten from it. The last record of a row
    id wins; a row cut short by a kill (the CSV's torn last line) is dropped."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.csv = self.out / "results.csv"
        self.parquet = self.out / "results.parquet"
        self.latest: dict = {}
        self._file = None
        self._wrote = 0.0
        if self.csv.exists():
            self._read()

    def _read(self) -> None:
        with self.csv.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                return
            if tuple(header) != NAMES:
                raise BatchError(
                    f"{self.csv} is not a results table of this version of drake-grasp batch; "
                    "choose another --out"
                )
            kinds = dict(COLUMNS)
            for cells in reader:
                if len(cells) != len(NAMES) or not cells[-1]:
                    continue  # torn by a kill (every record ends in its key)
                try:
                    rec = {n: _value(c, kinds[n]) for n, c in zip(NAMES, cells, strict=True)}
                except ValueError:
                    continue
                self.latest[rec["row"]] = rec

    def append(self, rec: dict) -> None:
        if self._file is None:
            new = not self.csv.exists() or self.csv.stat().st_size == 0
            self._file = self.csv.open("a", newline="")
            self._writer = csv.writer(self._file)
            if new:
                self._writer.writerow(NAMES)
        self._writer.writerow([_cell(rec[n]) for n in NAMES])
        self._file.flush()
        os.fsync(self._file.fileno())
        self.latest[rec["row"]] = rec
        if time.monotonic() - self._wrote > 2.0:
            self.write_parquet()

    def write_parquet(self) -> None:
        """The table (latest record per row) as Parquet, written to a temporary file and renamed."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        kinds = {str: pa.string(), float: pa.float64(), int: pa.int64(), bool: pa.bool_()}
        schema = pa.schema([(n, kinds[k]) for n, k in COLUMNS])
        table = pa.Table.from_pylist(list(self.latest.values()), schema=schema)
        tmp = self.parquet.with_suffix(".parquet.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, self.parquet)
        self._wrote = time.monotonic()

    def close(self) -> None:
        """Rewrite the CSV with the latest record per row (superseded ones dropped), and the
        Parquet file; both by a temporary file renamed over the old."""
        if self._file is not None:
            self._file.close()
            self._file = None
        if not self.latest:
            return
        tmp = self.csv.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(NAMES)
            for rec in self.latest.values():
                w.writerow([_cell(rec[n]) for n in NAMES])
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.csv)
        self.write_parquet()
