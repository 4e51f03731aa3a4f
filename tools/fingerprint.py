"""Fingerprint of a recording: a SHA-256 per float64 array, to show that a change moved no bit.

    python tools/fingerprint.py BAG [BAG ...]

For each bag it prints one line per signal — truth, measurement, command, diagnostics —
with the number of steps and the SHA-256 of the float64 array (steps in order, fields in
a fixed order). Two recordings whose lines are equal hold the same numbers bit for bit,
whatever the message layout they were recorded in.
"""

import hashlib
import sys

import numpy as np

from pos_analysis.summary import load_signals

_SIGNALS = ('truth', 'measurement', 'command', 'diagnostics')


def fingerprint(bag) -> dict:
    """{signal: (steps, sha256 hex)} of the recording at ``bag``."""
    signals = load_signals(bag)
    result = {}
    for name in _SIGNALS:
        array = np.ascontiguousarray(signals[name], dtype=np.float64)
        result[name] = (len(array), hashlib.sha256(array.tobytes()).hexdigest())
    return result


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
