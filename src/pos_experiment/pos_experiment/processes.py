"""Node processes started by the orchestrator, ended by their PID only.

Each node runs as its own process in its own session (so a Ctrl-C in the terminal reaches
the orchestrator alone, which then stops the nodes in order), with the suite's environment
(localhost-only DDS discovery) and its output in a log file. Stopping sends SIGINT to the
PID, then SIGTERM, then SIGKILL after grace periods: a wedged rclpy process can ignore the
first two. Each signal is followed by SIGCONT, so a stopped process handles it.
"""

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence

from pos_common.env import child_environment

__all__ = ['NodeProcess', 'last_error_line', 'stop_together']

_ESCALATION = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)


def last_error_line(log_path: Path) -> str:
    """The most telling line of a node's log: its last non-empty line."""
    try:
        lines = [line.strip() for line in log_path.read_text(errors='replace').splitlines()]
    except OSError:
        return ''
    lines = [line for line in lines if line]
    return lines[-1] if lines else ''


class NodeProcess:
    """One node process (see module docstring)."""

    def __init__(self, role: str, command: List[str], log_path: Path,
                 environment: Optional[Mapping[str, str]] = None):
        self.role = role
        self.command = command
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        self.process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
            env=child_environment(environment), start_new_session=True)

    @property
    def pid(self) -> int:
        return self.process.pid

    def poll(self) -> Optional[int]:
        return self.process.poll()

    def stop(self, grace_s: float = 5.0) -> int:
        """End the process by its PID (SIGINT, then SIGTERM, then SIGKILL); return its code."""
        return stop_together([self], grace_s)[self.role]

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the process by its PID (and SIGCONT after it unless it is
        SIGKILL); nothing if it has ended."""
        try:
            os.kill(self.process.pid, sig)
            if sig != signal.SIGKILL:
                # A stopped process (SIGSTOP, a debugger) keeps the signal pending until it
                # runs again: let it run, so it can end cleanly instead of waiting out both
                # grace periods.
                os.kill(self.process.pid, signal.SIGCONT)
        except ProcessLookupError:
            pass

    def wait_closed(self) -> int:
        """Wait for the ended process, close its log; its exit code."""
        code = self.process.wait()
        self._log.close()
        return code


def stop_together(processes: Sequence[NodeProcess], grace_s: float = 5.0) -> Dict[str, int]:
    """End ``processes`` by their PIDs at the same time: SIGINT to every one still running,
    then SIGTERM and SIGKILL to those still running after each grace period [s]; their exit
    codes by role. Together, not one after the other: each node's clean shutdown (rclpy's,
    the recorder's bag) takes its own second or two."""
    for sig in _ESCALATION:
        running = [p for p in processes if p.poll() is None]
        if not running:
            break
        for process in running:
            process.signal(sig)
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline and any(p.poll() is None for p in running):
            time.sleep(0.02)
    return {p.role: p.wait_closed() for p in processes}
