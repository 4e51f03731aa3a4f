"""``export_foxglove BAG --output FILE``: a recording as a Foxglove-ready MCAP.

The file holds the live view's channels (:mod:`pos_live.channels`: the same channels,
schemas and values the live bridge serves, built by the same code) for the recorded run,
decimated as every ``--every-steps``-th step (default: the live bridge's
``live_every_steps``, 10; 1: every step the bag holds), and the
run's events as Foxglove ``Log`` messages, in log-time order, written through foxglove-sdk
(``open_mcap``). It opens directly in the Foxglove app with ``config/foxglove/pointing.json``.

The blocks are read with ``pos_recording``'s bag reader and deserialized by rclpy's compiled
CDR (no node, no middleware; the recording's own schemas through mcap-ros2 when rclpy's
types cannot read them), then built block by block exactly as the bridge builds them.

Bad input (no such recording, a damaged one, an output that exists, a bad option) is one
line on stderr naming it and exit status 2; nothing is left at ``--output`` then.
"""

import argparse
import os
import sys
from pathlib import Path
from typing import List, Optional, Sequence

from pos_common.topic_names import CONTROLLER_SAMPLES, EVENTS, PLANT_SAMPLES, REFERENCE
from pos_live.bridge_parameters import PARAMETERS as BRIDGE_PARAMETERS
from pos_live.channels import (EVENTS_CHANNEL, Frame, LiveFrames, SdkChannels, block_signals,
                               log_fields)
from pos_recording.bag import BagReader
from pos_recording.errors import BagError

__all__ = ['export_frames', 'write_mcap', 'main', 'EXIT_BAD_INPUT']

EXIT_BAD_INPUT = 2
DEFAULT_EVERY_STEPS = BRIDGE_PARAMETERS['live_every_steps'].default
"""The export keeps the steps the live view does by default (``--every-steps 1``: all)."""


class ExportError(Exception):
    """The export cannot run: bad input, one line."""


def _event_frame(event) -> Frame:
    fields = log_fields(event)
    sec, nsec = fields['timestamp']
    return Frame(EVENTS_CHANNEL, sec * 1_000_000_000 + nsec, fields)


def _run_token(reader: BagReader) -> int:
    stored = reader.experiment_record.get('run_token', '')
    return int(stored) if stored.isdigit() else 0


def _frames_from_messages(messages, run_token: int, every_steps: int) -> List[Frame]:
    """The frames of ``messages`` ((topic, decoded message) in the recorded order), block by
    block as the live bridge builds them; messages of another run are left out."""
    builder, frames = LiveFrames(every_steps), []
    for topic, message in messages:
        token = message.run_token
        if run_token and token and token != run_token:
            continue                     # another run's (read_signals counts them foreign)
        if topic == EVENTS:
            frames.append(_event_frame(message))
        else:
            frames += builder.frames(block_signals(topic, message), message.step_period_s)
    frames.sort(key=lambda frame: frame.log_time_ns)
    return frames


def _deserialized(reader: BagReader):
    """(topic, message) of the recording, deserialized by rclpy (compiled: a 4 s run's
    blocks in well under a second, where the pure-Python CDR reader takes seconds)."""
    from rclpy.serialization import deserialize_message
    from pos_pointing_msgs.msg import ControllerSamples, Event, PlantSamples, ReferenceChunk
    types = {REFERENCE: ReferenceChunk, PLANT_SAMPLES: PlantSamples,
             CONTROLLER_SAMPLES: ControllerSamples, EVENTS: Event}
    for topic, _, data in reader.raw_messages(list(types)):
        yield topic, deserialize_message(data, types[topic])


def _decoded(reader: BagReader):
    """(topic, message) decoded with the recording's own schemas (a recording of another
    version of the messages, which rclpy's current types do not read)."""
    for item in reader.messages([REFERENCE, PLANT_SAMPLES, CONTROLLER_SAMPLES, EVENTS]):
        yield item.topic, item.message


def export_frames(bag, every_steps: int = DEFAULT_EVERY_STEPS) -> List[Frame]:
    """Every frame of the live view for the recording at ``bag``, in log-time order.

    Raises
    ------
    BagError
        The recording is missing, truncated before any data, or corrupted.
    """
    reader = BagReader(bag)
    run_token = _run_token(reader)
    try:
        return _frames_from_messages(_deserialized(reader), run_token, every_steps)
    except (TypeError, ValueError, AttributeError, RuntimeError):
        # rclpy could not deserialize a message (a recording of other definitions)
        return _frames_from_messages(_decoded(reader), run_token, every_steps)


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
    parser.add_argument('--every-steps', type=int, default=DEFAULT_EVERY_STEPS,
                        help='Keep the steps that are multiples of this (default '
                             f'{DEFAULT_EVERY_STEPS}, as the live bridge; 1: every step)')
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
