"""The remote stage's packets, options and the client's error (ROS-free).

Packets (little-endian, every field 8-byte aligned so that compiled code reads them as
int64 / float64 words: :mod:`pos_realtime.remote_link`): a hello (the client's address),
commands (step, u_x, u_y [V]) and samples (step, its deadline [ns, CLOCK_MONOTONIC of this
machine], measured and true tilt [rad], the held drive [V], counters, then the stage's
recorded row of that step: :data:`pos_plant_sim.kernels.RECORDED_OUTPUTS` and the stacks'
hysteresis state, as the plant node records it — a simulator's privilege; a real DAQ sends
its readings only). Loopback only, unless ``--allow-non-loopback``. The stage's options
(:class:`StageOptions`) are its command line's (:mod:`pos_realtime.remote_stage`).
"""

import math
import struct
from dataclasses import dataclass

import numpy as np

from pos_common.errors import ConfigError
from pos_plant_sim.kernels import RECORDED_OUTPUTS

__all__ = ['HELLO', 'COMMAND', 'SAMPLE', 'SAMPLE_WORDS', 'HELLO_TAG', 'COMMAND_TAG',
           'SAMPLE_TAG', 'DIE_STATUS', 'plant_row', 'LinkLost', 'StageOptions',
           'STAGE_OPTION_NAMES']

HELLO = struct.Struct('<4s')
COMMAND = struct.Struct('<4s4xqdd')
"""b'PCMD' (and 4 bytes of padding), the step the command answers, u_x, u_y [V]."""
SAMPLE = struct.Struct('<4s4xqqddddddqqqqq')
"""b'PSMP' (and 4 bytes of padding), step, its deadline [ns], measured x, y, truth x, y
[rad], held drive x, y [V], commands received, commands dropped (fault injection), commands
late, the highest step a received command answered (−1: none), watchdog step (−1: not
tripped); the stage's recorded row follows (float64 each, :func:`plant_row`)."""
SAMPLE_WORDS = SAMPLE.size // 8
"""8-byte words of a sample before its recorded row."""
HELLO_TAG, COMMAND_TAG, SAMPLE_TAG = b'PHEL', b'PCMD', b'PSMP'
"""The first four bytes of a hello, a command and a sample."""
DIE_STATUS = 3
"""Exit status of ``--die-at-step``."""


def plant_row(out, hysteresis: np.ndarray) -> np.ndarray:
    """The recorded row of a step (:data:`pos_plant_sim.kernels.RECORDED_OUTPUTS` of the
    plant's output record ``out``, then the hysteresis state), as the paced loop records it
    (:func:`pos_realtime.loop._record_plant`)."""
    return np.concatenate([np.ravel(out[name]).astype(float) for name, _ in RECORDED_OUTPUTS]
                          + [np.asarray(hysteresis, dtype=float)])


class LinkLost(TimeoutError):
    """No sample from the remote stage within the client's timeout."""


@dataclass(frozen=True)
class StageOptions:
    """The remote stage's clock, watchdog and faults (units in the names)."""

    period_s: float = 1e-4              # the simulated stage's Ts
    pace: float = 1.0                   # its clock's period is period_s / pace (0.1: 10x slower)
    steps: int = 0                      # 0: until SIGTERM / SIGINT
    link_timeout_s: float = 0.005
    ramp_v_per_s: float = 100.0
    delay_ms: float = 0.0
    delay_at_step: int = 0
    delay_steps: int = 0
    drop_fraction: float = 0.0
    fault_seed: int = 0
    die_at_step: int = -1
    realtime_priority: int = 0          # SCHED_FIFO priority of its clock's thread, 0: normal

    def __post_init__(self):
        checks = [('period_s', 0 < self.period_s <= 0.01, 'in (0, 0.01] s'),
                  ('pace', 0 < self.pace <= 10, 'in (0, 10] (1: real time)'),
                  ('steps', self.steps >= 0, '≥ 0 (0: until stopped)'),
                  ('link_timeout_s', 0 < self.link_timeout_s < math.inf, '> 0 s'),
                  ('ramp_v_per_s', 0 < self.ramp_v_per_s < math.inf, '> 0 V/s'),
                  ('delay_ms', 0 <= self.delay_ms < 10_000, 'in [0, 10000) ms'),
                  ('delay_at_step', self.delay_at_step >= 0, '≥ 0'),
                  ('delay_steps', self.delay_steps >= 0, '≥ 0'),
                  ('drop_fraction', 0 <= self.drop_fraction <= 1, 'in [0, 1]'),
                  ('die_at_step', self.die_at_step >= -1, '≥ 0, or −1 (never)'),
                  ('realtime_priority', 0 <= self.realtime_priority <= 99,
                   'in [0, 99] (0: the normal scheduler)')]
        for name, good, allowed in checks:
            if not good:
                raise ConfigError(f'{name} = {getattr(self, name)!r}: must be {allowed}')


STAGE_OPTION_NAMES = tuple(StageOptions.__dataclass_fields__)
"""The options' names (the command line's ``--<name with dashes>``)."""
