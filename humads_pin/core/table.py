"""The one reader of numeric CSV inputs (a reference trace, a road path): a header naming the
columns, one finite number per cell, every problem one InputError line naming the file, the
line (the header is line 1) and the column."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from humads_pin.core.errors import InputError


def read_numeric_csv(
    path: str | Path,
    what: str,
    columns: Sequence[str],
    optional: Sequence[str] = (),
    expected: str | None = None,
) -> tuple[dict[str, np.ndarray], list[int]]:
    """Read the named columns of a CSV file; other columns are ignored, blank lines skipped.

    Args:
        path: the file.
        what: how errors name the file ("reference file", "path file").
        columns: required column names.
        optional: columns read when the header has them.
        expected: how the error for a missing column describes the header (default: the list).

    Returns:
        ({column: values}, the file line number of each data row).
    """
    expected = expected or f"a header with {', '.join(columns)}"
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            missing = [c for c in columns if c not in header]
            if missing:
                raise InputError(
                    f"{what} {path}: missing column(s) {', '.join(missing)}; expected {expected}"
                )
            names = [*columns, *(c for c in optional if c in header)]
            idx = [header.index(c) for c in names]
            cols: list[list[float]] = [[] for _ in names]
            lines: list[int] = []
            for row in reader:
                if not any(cell.strip() for cell in row):
                    continue  # blank line
                for k, (col, i) in enumerate(zip(names, idx, strict=True)):
                    cell = row[i].strip() if i < len(row) else ""
                    try:
                        value = float(cell)
                    except ValueError:
                        value = math.nan
                    if not math.isfinite(value):
                        shown = cell if len(cell) <= 40 else cell[:37] + "..."
                        raise InputError(
                            f"{what} {path}: line {reader.line_num} column {col}: {shown!r} "
                            "is not a finite number"
                        )
                    cols[k].append(value)
                lines.append(reader.line_num)
    except FileNotFoundError:
        raise InputError(
            f"{what} {path}: not found; expected a CSV file with columns {', '.join(columns)}"
        ) from None
    except IsADirectoryError:
        raise InputError(f"{what} {path}: is a folder; expected a CSV file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(
            f"{what} {path}: cannot be read ({exc}); expected a CSV text file"
        ) from None
    return {n: np.array(c) for n, c in zip(names, cols, strict=True)}, lines
