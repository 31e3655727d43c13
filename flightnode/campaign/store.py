"""A campaign's rows on disk: a directory of small Parquet files, one per batch, read as one table.

Each batch is written whole or not at all: to a hidden temporary name, synced, then renamed
(``os.replace``: atomic on one filesystem), so a campaign killed at any point leaves only
complete files (a single Parquet file with a row group per batch is unreadable until closed).
Readers skip the hidden names, take the union of the files' schemas (a metric only some
scenarios have is null elsewhere), and keep the first row of a key (a key is never written
twice by one campaign, but two campaigns writing to one directory could). The client is the
only writer: the workers return rows.

Columns: the fixed ones (``FIXED``: the key, the run's parameters, pass / survived, the error,
timings, code version, the report as JSON, the replay command) and one float64 column per
flattened metric (``m.…``).
"""

from __future__ import annotations

import logging
import os
import time
import uuid
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

log = logging.getLogger(__name__)

FIXED = pa.schema([
    ("key", pa.string()), ("campaign", pa.string()), ("airframe", pa.string()),
    ("scenario", pa.string()), ("seed", pa.int64()), ("driver", pa.string()),
    ("turbulence", pa.string()), ("wind_north_mps", pa.float64()), ("wind_east_mps", pa.float64()),
    ("wind_down_mps", pa.float64()),
    ("accel_bias_x_mps2", pa.float64()), ("accel_bias_y_mps2", pa.float64()),
    ("accel_bias_z_mps2", pa.float64()), ("gyro_bias_x_radps", pa.float64()),
    ("gyro_bias_y_radps", pa.float64()), ("gyro_bias_z_radps", pa.float64()),
    ("thrust_error", pa.float64()), ("mass_error", pa.float64()), ("inertia_error", pa.float64()),
    ("lag_error", pa.float64()), ("fault", pa.string()), ("design", pa.string()),
    ("params_json", pa.string()),
    ("passed", pa.bool_()), ("survived", pa.bool_()), ("failsafe", pa.string()), ("events", pa.string()),
    ("error", pa.string()), ("traceback", pa.string()), ("wall_s", pa.float64()),
    ("sim_time_s", pa.float64()), ("started_unix_s", pa.float64()), ("code_version", pa.string()),
    ("host", pa.string()), ("pid", pa.int64()), ("report_json", pa.string()), ("replay", pa.string()),
    ("artifacts", pa.string()),
])
FIXED_NAMES = frozenset(FIXED.names)
PART_GLOB = "part-*.parquet"


def batch_schema(rows: list[dict[str, Any]]) -> pa.Schema:
    """FIXED, then every metric column the batch has, float64, sorted."""
    metrics = sorted({k for r in rows for k in r if k.startswith("m.")})
    return pa.schema(list(FIXED) + [(m, pa.float64()) for m in metrics])


class Store:
    """The rows of a campaign in ``directory`` (module docstring)."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def parts(self) -> list[Path]:
        return sorted(self.directory.glob(PART_GLOB))

    def write(self, rows: list[dict[str, Any]]) -> Path | None:
        """One part file holding ``rows``, atomically; None for no rows."""
        if not rows:
            return None
        table = pa.Table.from_pylist(rows, schema=batch_schema(rows))
        name = f"part-{time.time_ns()}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.directory / f".{name}.tmp"   # hidden: readers skip it
        pq.write_table(table, tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, self.directory / name)
        fd = os.open(self.directory, os.O_RDONLY)
        try:
            os.fsync(fd)   # the rename itself, against a power cut
        finally:
            os.close(fd)
        return self.directory / name

    def _readable(self, columns: list[str] | None = None) -> list[pa.Table]:
        tables = []
        for p in self.parts():
            try:
                tables.append(pq.read_table(p, columns=columns))
            except (pa.ArrowInvalid, OSError) as exc:   # not ours, or damaged: said, skipped
                log.warning("skipping unreadable part %s: %s", p, exc)
        return tables

    def keys(self) -> dict[str, bool]:
        """key -> whether its row is an error row, for every row on disk."""
        out: dict[str, bool] = {}
        for t in self._readable(["key", "error"]):
            for k, e in zip(t["key"].to_pylist(), t["error"].to_pylist()):
                out.setdefault(k, e is not None)
        return out

    def verdicts(self) -> dict[str, str]:
        """key -> "passed", "failed" or "error", for every row on disk."""
        out: dict[str, str] = {}
        for t in self._readable(["key", "passed", "error"]):
            for k, p, e in zip(t["key"].to_pylist(), t["passed"].to_pylist(), t["error"].to_pylist()):
                out.setdefault(k, "error" if e is not None else ("passed" if p else "failed"))
        return out

    def table(self) -> pa.Table | None:
        """Every row (the first of each key), the union of the parts' columns; None if none."""
        tables = self._readable()
        if not tables:
            return None
        table = pa.concat_tables(tables, promote_options="permissive")
        keys = table["key"].to_pylist()
        first: dict[str, int] = {}
        for i, k in enumerate(keys):
            first.setdefault(k, i)
        if len(first) != len(keys):
            table = table.take(sorted(first.values()))
        return table

    def drop_keys(self, keys: set[str]) -> int:
        """Rewrite the parts without the rows of ``keys`` (error rows a new attempt replaces);
        the number of rows dropped."""
        dropped = 0
        for p in self.parts():
            t = pq.read_table(p)
            mask = [k not in keys for k in t["key"].to_pylist()]
            if all(mask):
                continue
            dropped += mask.count(False)
            kept = t.filter(pa.array(mask))
            if kept.num_rows:
                tmp = self.directory / f".{p.name}.tmp"
                pq.write_table(kept, tmp)
                os.replace(tmp, p)
            else:
                p.unlink()
        return dropped
