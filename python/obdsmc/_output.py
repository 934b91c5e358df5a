"""Where a table's text goes: a path, an open text stream, or back to the caller (as pandas' ``to_csv`` does)."""

from __future__ import annotations

import io
import os
from typing import IO, Callable, Union, cast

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
