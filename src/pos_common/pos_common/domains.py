"""A ROS_DOMAIN_ID of one's own on this host: a test session's, a sweep case's through the
nodes (ROS-free: the tests' conftest claims one before rclpy is loaded).

Two test sessions side by side, or a sweep beside them, must never share a DDS domain: their
nodes, start signals and strangers would cross-talk. Each claims an id by holding an
exclusive ``flock`` on a lock file per id in the temporary directory, for as long as it
runs; the kernel drops the lock with the process, so one that crashed frees its id.
"""

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO, MutableMapping, Optional, Sequence, Tuple

__all__ = ['DOMAIN_IDS', 'claim_domain_id', 'session_domain_id']

DOMAIN_IDS = range(20, 100)
"""The ids claimed from (DDS allows 0-101 on Linux, 0-232 with fewer nodes; below 20 are left
to the user's own graphs)."""


def claim_domain_id(directory: Optional[Path] = None, ids: Sequence[int] = DOMAIN_IDS,
                    start: Optional[int] = None) -> Tuple[int, IO]:
    """The first id of ``ids`` (from ``start``, or a place that depends on the PID, so
    processes rarely try the same one first) whose lock file no one holds (the file's name
    is the one test sessions of every version of the suite use), and the open lock file: the
    claim lasts until it is closed or the process ends. A process holds each id once: a
    second claim here takes the next free one.

    Raises
    ------
    RuntimeError
        Every id is held by another session.
    """
    directory = Path(directory or tempfile.gettempdir())
    if not ids:
        raise RuntimeError('no ROS_DOMAIN_ID to claim from')
    first = (os.getpid() if start is None else start) % len(ids)
    for offset in range(len(ids)):
        domain = ids[(first + offset) % len(ids)]
        handle = open(directory / f'pos-test-ros-domain-{domain}.lock', 'a')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:               # held by another session (or another claim here)
            handle.close()
            continue
        return domain, handle
    raise RuntimeError(f'every ROS_DOMAIN_ID in [{ids[0]}, {ids[-1]}] is held by another '
                       f'process (lock files in {directory}); set ROS_DOMAIN_ID to choose one')


def session_domain_id(environ: MutableMapping[str, str],
                      directory: Optional[Path] = None) -> Optional[IO]:
    """Set ``environ['ROS_DOMAIN_ID']`` to a claimed id, unless it is given (an explicit id
    is the user's choice, used as it is); return the lock to keep for the session (None
    for a given id)."""
    if environ.get('ROS_DOMAIN_ID'):
        return None
    domain, lock = claim_domain_id(directory)
    environ['ROS_DOMAIN_ID'] = str(domain)
    return lock
