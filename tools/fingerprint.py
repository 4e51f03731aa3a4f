"""Fingerprint of a recording: a SHA-256 per float64 array, to show that a change moved no bit.

    python tools/fingerprint.py BAG [BAG ...]

For each bag it prints one line per signal — truth, measurement, command, diagnostics —
with the number of steps and the SHA-256 of the float64 array (steps in order, fields in
a fixed order). Two recordings whose lines are equal hold the same numbers bit for bit,
whatever the message layout they were recorded in. The rows are hashed block by block as
the recording is read (:func:`pos_analysis.summary.signal_rows`), in memory that does not
grow with its length: the same digest as of the whole array's bytes.
"""

import hashlib
import sys

import numpy as np

from pos_analysis.signals import BLOCK_ROWS
from pos_analysis.summary import signal_rows

_SIGNALS = ('truth', 'measurement', 'command', 'diagnostics')


def fingerprint(bag) -> dict:
    """{signal: (steps, sha256 hex)} of the recording at ``bag``."""
    digests = {name: hashlib.sha256() for name in _SIGNALS}
    steps = dict.fromkeys(_SIGNALS, 0)
    for name, rows in signal_rows(bag, block_rows=BLOCK_ROWS):
        digests[name].update(np.ascontiguousarray(rows, dtype=np.float64).tobytes())
        steps[name] += len(rows)
    return {name: (steps[name], digests[name].hexdigest()) for name in _SIGNALS}


def main(argv=None) -> int:
    bags = sys.argv[1:] if argv is None else argv
    if not bags:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    for bag in bags:
        print(bag)
        for name, (steps, digest) in fingerprint(bag).items():
            print(f'  {name:12s} {steps:7d} steps  sha256 {digest}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
