"""``export_foxglove BAG --output FILE``: a recording as a Foxglove-ready MCAP (ROS-free).

The file holds the live view's channels (:mod:`pos_live.channels`: the same channels,
schemas and values the live bridge serves, built by the same code) for the recorded run,
decimated as every ``--every-steps``-th step (default 1: every step the bag holds), and the
run's events as Foxglove ``Log`` messages, in log-time order, written through foxglove-sdk
(``open_mcap``). It opens directly in the Foxglove app with ``config/foxglove/pointing.json``.

Bad input (no such recording, a damaged one, an output that exists, a bad option) is one
line on stderr naming it and exit status 2; nothing is left at ``--output`` then.
"""

import argparse
import os
import sys
from pathlib import Path
from typing import List, Optional, Sequence

from pos_analysis.signals import read_signals
from pos_common.topic_names import CONTROLLER_SAMPLES, EVENTS, PLANT_SAMPLES, REFERENCE
from pos_live.channels import EVENTS_CHANNEL, Frame, LiveFrames, SdkChannels, log_fields
from pos_recording.bag import BagReader
from pos_recording.errors import BagError

__all__ = ['export_frames', 'write_mcap', 'main', 'EXIT_BAD_INPUT']

EXIT_BAD_INPUT = 2


class ExportError(Exception):
    """The export cannot run: bad input, one line."""


def export_frames(bag, every_steps: int = 1) -> List[Frame]:
    """Every frame of the live view for the recording at ``bag``, in log-time order.

    Raises
    ------
    BagError
        The recording is missing, truncated before any data, or corrupted.
    """
    signals = read_signals(bag, topics=[REFERENCE, PLANT_SAMPLES, CONTROLLER_SAMPLES])
    frames = list(LiveFrames(every_steps).frames(signals))
    reader = BagReader(bag)
    for item in reader.messages([EVENTS]):
        token = item.message.run_token
        if signals.run_token and token and token != signals.run_token:
            continue                     # another run's event (signals.foreign counts them)
        fields = log_fields(item.message)
        sec, nsec = fields['timestamp']
        frames.append(Frame(EVENTS_CHANNEL, sec * 1_000_000_000 + nsec, fields))
    frames.sort(key=lambda frame: frame.log_time_ns)
    return frames


def write_mcap(frames: Sequence[Frame], output: Path) -> None:
    """Write ``frames`` to the MCAP file ``output`` (which must not exist) through
    foxglove-sdk; written to a temporary file beside it and renamed, so a failure leaves
    nothing at ``output``."""
    import foxglove
    output = Path(output)
    partial = output.with_name(f'.{output.name}.partial')
    context = foxglove.Context()
    try:
        writer = foxglove.open_mcap(partial, allow_overwrite=True, context=context)
        channels = SdkChannels(context)
        for frame in frames:
            channels.publish(frame)
        writer.close()
        if output.exists():
            raise ExportError(f'--output {str(output)!r}: exists (give a new file)')
        os.replace(partial, output)
    finally:
        if partial.exists():
            partial.unlink()


def _arguments(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='export_foxglove',
        description='Write a recording as a Foxglove-ready MCAP: the live view\'s channels '
                    '(reference, tilt, error, drive, MVSTC estimates, deadlines, events).')
    parser.add_argument('bag', help='The recording (bag directory or .mcap file)')
    parser.add_argument('--output', required=True, help='The MCAP file to write (new)')
    parser.add_argument('--every-steps', type=int, default=1,
                        help='Keep the steps that are multiples of this (default 1: all)')
    return parser.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    arguments = _arguments(argv)
    output = Path(arguments.output)
    try:
        if arguments.every_steps < 1:
            raise ExportError(f'--every-steps = {arguments.every_steps}: must be >= 1')
        if output.exists():
            raise ExportError(f'--output {str(output)!r}: exists (give a new file)')
        if not output.parent.is_dir():
            raise ExportError(f'--output {str(output)!r}: no such directory '
                              f'{str(output.parent)!r}')
        frames = export_frames(arguments.bag, arguments.every_steps)
        if not frames:
            raise ExportError(f'{arguments.bag}: the recording holds no sample of the run')
        write_mcap(frames, output)
    except (ExportError, BagError) as error:
        print(f'export_foxglove: {error}', file=sys.stderr, flush=True)
        return EXIT_BAD_INPUT
    print(f'export_foxglove: wrote {len(frames)} messages to {output}', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
