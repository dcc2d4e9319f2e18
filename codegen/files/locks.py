"""locks.py - exclusive locks on folders (flock on the folder itself), so concurrent generations and builds queue."""
from __future__ import annotations

import fcntl
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_GUARD = threading.Lock()
_HELD: dict[str, tuple[threading.RLock, list[int]]] = {}   # folder -> (thread lock, [depth, fd])


@contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on `folder` (created if missing) for the block.

    The lock is flock(2) on the folder's own descriptor, so it leaves no file
    behind and is released by the kernel if the process dies. It is reentrant
    within a process (a nested call on the same folder does not deadlock) and
    excludes other threads of the process as well as other processes.
    """
    folder.mkdir(parents=True, exist_ok=True)
    key = os.path.realpath(folder)
    with _GUARD:
        entry = _HELD.setdefault(key, (threading.RLock(), [0, -1]))
    rlock, state = entry
    with rlock:
        if state[0] == 0:
            fd = os.open(key, os.O_RDONLY | os.O_DIRECTORY)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except BaseException:
                os.close(fd)
                raise
            state[1] = fd
        state[0] += 1
        try:
            yield
        finally:
            state[0] -= 1
            if state[0] == 0:
                fd, state[1] = state[1], -1
                fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)
