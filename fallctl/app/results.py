"""A campaign's rows on disk: a Parquet dataset under ``DIR/results/``, appended by batches.

Each batch of rows that arrive together is one file ``part-<ns>-<pid>.parquet``, written
to a temporary name first and renamed into place, so that a campaign killed at any
instant leaves whole files only: a row is either on disk or lost with its batch, never
half written. Batches may hold different columns (an error row has no metrics, a
column of one batch may be all null), so :func:`read_results` unifies the files'
schemas before reading them as one ``pyarrow.dataset``. A (sample, controller) pair is
written once by construction (``--resume`` skips the pairs on disk); reading keeps the
first row of a pair all the same, so a duplicate could never count twice.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

RESULTS_DIR = "results"
PAIR = ("sample", "controller")


def part_files(out_dir: str | Path) -> list[Path]:
    """The dataset's files, in the order they were written."""
    return sorted((Path(out_dir) / RESULTS_DIR).glob("part-*.parquet"))


def append_rows(out_dir: str | Path, rows: list[dict]) -> Path | None:
    """Write ``rows`` (dicts of scalars) as one new file of the dataset; None if empty."""
    if not rows:
        return None
    folder = Path(out_dir) / RESULTS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    name = f"part-{time.time_ns():020d}-{os.getpid()}.parquet"
    tmp = folder / f".{name}.tmp"
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    os.replace(tmp, folder / name)
    return folder / name


def read_results(out_dir: str | Path) -> pa.Table:
    """Every row of the dataset as one table (an empty table if there is none).

    One row per (sample, controller) pair: the first written.
    """
    files = part_files(out_dir)
    if not files:
        return pa.table({})
    schema = pa.unify_schemas([pq.read_schema(f) for f in files], promote_options="permissive")
    table = ds.dataset([str(f) for f in files], schema=schema, format="parquet").to_table()
    keys = list(zip(*(table.column(c).to_pylist() for c in PAIR), strict=True))
    first = {}
    for i, key in enumerate(keys):
        first.setdefault(key, i)
    return table if len(first) == len(keys) else table.take(sorted(first.values()))


def finished_pairs(out_dir: str | Path) -> set[tuple[str, str]]:
    """The (sample, controller) pairs already on disk (read from the pair columns only)."""
    files = part_files(out_dir)
    if not files:
        return set()
    pairs = set()
    for f in files:
        t = pq.read_table(f, columns=list(PAIR))
        pairs.update(zip(*(t.column(c).to_pylist() for c in PAIR), strict=True))
    return pairs


def read_rows(out_dir: str | Path) -> list[dict]:
    """:func:`read_results` as a list of dicts (None for a missing value)."""
    return read_results(out_dir).to_pylist()


__all__ = [
    "RESULTS_DIR",
    "append_rows",
    "finished_pairs",
    "part_files",
    "read_results",
    "read_rows",
]
