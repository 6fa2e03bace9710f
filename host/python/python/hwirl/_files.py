"""Files written whole or not at all (the Python side of the crate's atomic writes)."""

from __future__ import annotations

import contextlib
import os
from typing import IO, Iterator, Union


@contextlib.contextmanager
def atomic_open(path: Union[str, os.PathLike], mode: str = "w") -> Iterator[IO]:
    """Open ``path.part`` for writing; on success it replaces ``path``, on an exception it
    is removed and ``path`` is left as it was."""
    tmp = f"{os.fspath(path)}.part"
    try:
        with open(tmp, mode, newline="" if "b" not in mode else None) as out:
            yield out
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
