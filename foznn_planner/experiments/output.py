# SPDX-License-Identifier: Apache-2.0
"""The experiments' outputs, written one way: trajectory CSVs, summary tables, parallel runs."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from .parallel import run_parallel

__all__ = ["Block", "run_logged", "write_columns", "write_summaries"]

S = TypeVar("S")
R = TypeVar("R")

#: A block of columns: (names, values of shape (K,) or (K, len(names)), format spec).
Block = tuple[Sequence[str], np.ndarray, str]


def write_columns(path: Path, blocks: Sequence[Block]) -> None:
    """Write the blocks side by side: a header of every name, then K rows (format spec ``d``
    writes integers)."""
    columns = []
    for names, values, fmt in blocks:
        values = np.asarray(values)
        values = values.reshape(len(values), -1)
        if values.shape[1] != len(names):
            raise ValueError(f"{len(names)} names for {values.shape[1]} columns")
        columns.append((values, fmt))
    header = [name for names, _, _ in blocks for name in names]
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for k in range(len(columns[0][0]) if columns else 0):
            row: list[object] = []
            for values, fmt in columns:
                if fmt == "d":
                    row += [int(v) for v in values[k]]
                else:
                    row += [format(v, fmt) for v in values[k]]
            writer.writerow(row)


def _json_default(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_summaries(
    rows: Sequence[dict[str, Any]],
    out: Path,
    columns: Sequence[tuple[str, str]],
    cell: Callable[[str, Any], str],
) -> tuple[Path, Path]:
    """``out/summary.json`` (the rows) and ``out/summary.md`` (one table row per run): the
    ``columns`` (key, heading), each value shown by ``cell(key, value)``."""
    json_path, md_path = out / "summary.json", out / "summary.md"
    json_path.write_text(json.dumps(list(rows), indent=2, default=_json_default) + "\n")
    lines = [
        "| " + " | ".join(c[1] for c in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    for row in rows:
        lines.append("| " + " | ".join(cell(k, row.get(k)) for k, _ in columns) + " |")
    md_path.write_text("\n".join(lines) + "\n")
    return json_path, md_path


def run_logged(
    run: Callable[[S], R],
    specs: Sequence[S],
    out: Path,
    jobs: int | None,
    write_csv: Callable[[R, Path], None],
    describe: Callable[[R], str],
    log: Callable[[str], None] = print,
) -> list[R]:
    """Run the specs on ``jobs`` processes (default: all cores); as each lands, write its CSV
    to ``out/runs/<label>.csv`` and log ``describe(result)`` with the progress."""
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)

    def done(count: int, res: Any, elapsed: float) -> None:
        write_csv(res, runs_dir / f"{res.spec.label}.csv")
        log(
            f"[{count:3d}/{len(specs)}] {res.spec.label:28s} {describe(res)} "
            f"({res.wall_time:.1f} s run, {elapsed:.0f} s elapsed)"
        )

    return run_parallel(run, specs, jobs, done)
