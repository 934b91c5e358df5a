"""Where a table's text goes: a path, an open text stream, or back to the caller (as pandas' ``to_csv`` does);
and the Markdown and CSV files of ``obdsmc reproduce``, all in one format."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO, Any, Callable, Union, cast

#: A destination: ``None`` (return the text), a path, or an open text stream.
Destination = Union[str, "os.PathLike[str]", IO[str], None]


def write_text(path: Destination, write: Callable[[IO[str]], None]) -> str | None:
    """Run ``write`` on a text stream: one opened at ``path`` (UTF-8, ``newline=""`` as the csv module wants),
    ``path`` itself when it has a ``write`` method, or a buffer whose text is returned when ``path`` is ``None``."""
    if path is None:
        buf = io.StringIO()
        write(buf)
        return buf.getvalue()
    if hasattr(path, "write"):
        write(cast("IO[str]", path))
        return None
    with open(path, "w", encoding="utf-8", newline="") as f:
        write(f)
    return None


def write_lines(path: Path, lines: Sequence[str]) -> Path:
    """A text file (a Markdown report) of ``lines``, one per line, UTF-8; returns ``path``."""
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_csv(path: Path, header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> Path:
    """A CSV file: the ``header`` row, then ``rows`` (UTF-8, the csv module's default dialect); returns ``path``."""
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path
