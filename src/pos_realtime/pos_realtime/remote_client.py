"""The loop's side of the remote stage from Python: a :class:`~pos_realtime.seam.Stage` (ROS-free).

The client (:class:`RemoteStageClient`, a :class:`~pos_realtime.seam.Stage`) reads the
newest sample (blocking, with a timeout) and writes the drive for that step. The loop over
it (:func:`run_remote`) runs the law's own step from Python each period (``law.update``):
the loop is paced by the stage's samples, as a hardware-timed single-point DAQ paces its
reader. (The compiled side, without the GIL: :mod:`pos_realtime.remote_link`.)
"""

import copy
import select
import socket
import time
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from pos_realtime.seam import Stage, StageLimits
from pos_realtime.stage_protocol import (COMMAND, COMMAND_TAG, HELLO, HELLO_TAG, SAMPLE,
                                         SAMPLE_TAG, LinkLost)

__all__ = ['RemoteStageClient', 'RemoteRun', 'run_remote']

class RemoteStageClient(Stage):
    """The loop's side of the remote stage at ``address`` (host, port): the first
    :meth:`read` says hello (the stage's clock starts); :meth:`read` blocks until a newer
    sample arrives (``timeout_s``, then :class:`LinkLost`) and returns the
    newest; :meth:`write` sends the drive answering it. ``sample`` is the newest sample's
    fields, ``received_ns`` when it was read (CLOCK_MONOTONIC)."""

    def __init__(self, address: Tuple[str, int], sample_period_s: float = 1e-4,
                 u_limit_v: float = 5.0, timeout_s: float = 0.1):
        self.sample_period_s = sample_period_s
        self._limits = StageLimits(u_limit_v)
        self.timeout_s = timeout_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.connect(address)
        self.sock.setblocking(False)
        self._said_hello = False
        self.step = -1
        self.sample: Optional[tuple] = None
        self.received_ns = 0

    @property
    def limits(self) -> StageLimits:
        return self._limits

    def read(self) -> np.ndarray:
        if not self._said_hello:        # the first read starts the stage's clock
            self.sock.send(HELLO.pack(HELLO_TAG))
            self._said_hello = True
        end = time.monotonic_ns() + int(self.timeout_s * 1e9)
        newest = None
        while newest is None:
            newest = self._newest()
            if newest is not None:
                break
            left = end - time.monotonic_ns()
            if left <= 0:
                raise LinkLost(f'remote stage: no sample after step {self.step} within '
                               f'{self.timeout_s} s')
            select.select([self.sock], [], [], left / 1e9)
        self.received_ns = time.monotonic_ns()
        self.sample, self.step = newest, newest[1]
        return np.array(newest[3:5])

    def _newest(self):
        newest = None
        while True:
            try:
                packet = self.sock.recv(65536)
            except (BlockingIOError, ConnectionRefusedError):
                return newest
            if len(packet) >= SAMPLE.size and packet[:4] == SAMPLE_TAG:
                sample = SAMPLE.unpack_from(packet)
                if sample[1] > self.step and (newest is None or sample[1] > newest[1]):
                    newest = sample

    def write(self, u_v) -> None:
        try:
            self.sock.send(COMMAND.pack(COMMAND_TAG, self.step, float(u_v[0]), float(u_v[1])))
        except ConnectionRefusedError:      # the stage is gone: read() will say so
            pass

    def close(self) -> None:
        self.sock.close()


@dataclass
class RemoteRun:
    """A loop over the remote stage, one row per step of the stage's clock from
    ``first_step`` (the first sample read) on: measured [rad], u [V] (steps, 2; NaN where
    skipped), lateness_ns (the sample's arrival minus its deadline; int64 min where
    skipped), missed (the drive sent after the period ended, or the step skipped: the loop
    read a newer sample)."""

    first_step: int
    measured: np.ndarray
    u: np.ndarray
    lateness_ns: np.ndarray
    missed: np.ndarray


def run_remote(client: RemoteStageClient, law, reference: np.ndarray, steps: int) -> RemoteRun:
    """``steps`` steps of the stage's clock with ``law`` (its ``update``, stepped from
    Python) on the remote stage; reference (≥ steps + 1, 2) [rad] indexed by the stage's
    step counted from the first sample read.

    Raises
    ------
    LinkLost
        No sample within the client's timeout (the stage died, or its link).
    """
    # The law's compiled step loads on its first call in a process (≈ 1 s from the cache):
    # taken on a copy before the stage's first sample, not in the loop.
    copy.deepcopy(law).update(np.asarray(reference[1], dtype=float), np.zeros(2))
    measured, u = np.full((steps, 2), np.nan), np.full((steps, 2), np.nan)
    lateness = np.full(steps, np.iinfo(np.int64).min, dtype=np.int64)
    missed = np.ones(steps, dtype=bool)
    period_ns = int(round(client.sample_period_s * 1e9))
    first = None
    while True:
        y = client.read()
        first = client.step if first is None else first
        i = client.step - first
        if i >= steps:
            return RemoteRun(first, measured, u, lateness, missed)
        deadline = client.sample[2]
        lateness[i] = client.received_ns - deadline
        measured[i] = y
        u[i] = law.update(reference[i + 1], y)[0]
        client.write(u[i])
        missed[i] = time.monotonic_ns() > deadline + period_ns
