# SPDX-License-Identifier: Apache-2.0
"""One CSV writer for the experiments' trajectories: named column blocks, one row per sample."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["Block", "write_columns"]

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
