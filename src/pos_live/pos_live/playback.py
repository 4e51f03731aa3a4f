"""``serve_recording BAG``: a recording served to Foxglove with its playback controls.

The live view's frames of the recording (:func:`pos_live.export.export_frames`: the same
channels, schemas and values the live bridge serves and the export writes) are played on
the wall clock through foxglove-sdk's WebSocket server, with the protocol's ranged playback
(``playback_time_range``, which implies the ``PlaybackControl`` capability): Foxglove's
play, pause, speed and seek act on the recording. Time is the run's (simulated time of a
lockstep run, wall time of a real-time one); the server's clock (``broadcast_time``)
follows the playback position. It starts paused at the recording's first frame, as a
player does; ``--play`` starts playing at once.

:class:`Playback` is the player without the server (a clock in, the frames due out), so its
arithmetic is tested on its own. No ROS graph is involved: a recording is played by this
process alone (the replay node serves a recording on the suite's topics instead, for a
live bridge beside it: ``docs/live.md``).

Bad input (no such recording, a damaged one, a bad option, a taken port) is one line on
stderr naming it and exit status 2.
"""

import argparse
import bisect
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence

from pos_live.export import DEFAULT_EVERY_STEPS, EXIT_BAD_INPUT, export_frames
from pos_live.channels import Frame, SdkChannels
from pos_recording.errors import BagError

__all__ = ['Playback', 'PlaybackView', 'serve_recording', 'main', 'PLAYING', 'PAUSED',
           'ENDED']

PLAYING, PAUSED, ENDED = 'playing', 'paused', 'ended'
"""The player's states (the protocol's Playing, Paused and Ended; it never buffers)."""

TICK_S = 0.01
"""How often the serving thread publishes what is due [s]: 100 Hz, finer than a screen
refreshes."""


@dataclass(frozen=True)
class PlaybackView:
    """The player's state as the protocol reports it: status, position [ns of the run's
    time], speed [× real time], whether a seek produced it."""

    status: str
    position_ns: int
    speed: float
    did_seek: bool = False


class Playback:
    """A recording's frames (in log-time order) played on a clock.

    The position advances as ``speed`` × the clock while playing; :meth:`due` hands out the
    frames whose log time the position has reached, each once, in order. A seek moves the
    position (clamped to the recording's range) and the next frame to the first at or after
    it; playing past the last frame ends the playback, and a play request after the end
    starts again from the first frame. Thread-safe: requests come from the server's thread,
    :meth:`due` from the serving thread.

    Parameters
    ----------
    frames : sequence of Frame
        In log-time order (:func:`~pos_live.export.export_frames`'s), at least one.
    clock_ns : callable, optional
        Monotonic time [ns] (default :func:`time.monotonic_ns`).
    """

    def __init__(self, frames: Sequence[Frame], clock_ns: Callable[[], int] = time.monotonic_ns):
        if not frames:
            raise ValueError('a playback needs at least one frame')
        self.frames = list(frames)
        self._times = [frame.log_time_ns for frame in self.frames]
        self.start_ns, self.end_ns = self._times[0], self._times[-1]
        self._clock = clock_ns
        self._lock = threading.Lock()
        self._status = PAUSED
        self._speed = 1.0
        self._position_at_anchor = self.start_ns   # the position when the clock read _anchor
        self._anchor = clock_ns()
        self._next = 0                             # index of the next frame to hand out

    def _position(self, now: int) -> int:
        if self._status != PLAYING:
            return self._position_at_anchor
        return min(self.end_ns, self._position_at_anchor
                   + round((now - self._anchor) * self._speed))

    def view(self, did_seek: bool = False) -> PlaybackView:
        """The state now."""
        with self._lock:
            return PlaybackView(self._status, self._position(self._clock()), self._speed,
                                did_seek)

    def request(self, play: bool, speed: float,
                seek_ns: Optional[int] = None) -> PlaybackView:
        """A client's request: play or pause, at ``speed`` (> 0; anything else keeps the
        current one), from ``seek_ns`` if given. Returns the state it leaves."""
        with self._lock:
            now = self._clock()
            position = self._position(now)
            if seek_ns is not None:
                position = min(max(int(seek_ns), self.start_ns), self.end_ns)
                self._next = bisect.bisect_left(self._times, position)
            elif play and self._status == ENDED:
                position, self._next = self.start_ns, 0
            if speed > 0:
                self._speed = float(speed)
            self._position_at_anchor, self._anchor = position, now
            if play and self._next < len(self.frames):
                self._status = PLAYING
            elif self._next >= len(self.frames):
                self._status = ENDED
            else:
                self._status = PAUSED
            return PlaybackView(self._status, position, self._speed, seek_ns is not None)

    def due(self) -> tuple:
        """(frames now due, in order; the position [ns]; whether this call ended the
        playback)."""
        with self._lock:
            now = self._clock()
            position = self._position(now)
            if self._status != PLAYING:
                return [], position, False
            stop = bisect.bisect_right(self._times, position, lo=self._next)
            frames, self._next = self.frames[self._next:stop], stop
            ended = self._next >= len(self.frames)
            if ended:
                self._status = ENDED
                self._position_at_anchor, self._anchor = self.end_ns, now
            return frames, position, ended


def _state_message(view: PlaybackView, request_id: Optional[str]):
    from foxglove.websocket import PlaybackState, PlaybackStatus
    status = {PLAYING: PlaybackStatus.Playing, PAUSED: PlaybackStatus.Paused,
              ENDED: PlaybackStatus.Ended}[view.status]
    return PlaybackState(status=status, current_time=view.position_ns,
                         playback_speed=view.speed, did_seek=view.did_seek,
                         request_id=request_id)


def _listener(playback: Playback, wake: threading.Event):
    """The server's listener (the SDK's ServerListener, whose other callbacks do nothing):
    playback control requests go to the player, and wake the serving thread."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_playback_control_request(self, request):
            return _answer(playback, wake, request)

    return Listener()


def _answer(playback: Playback, wake: threading.Event, request):
    """The state a playback control request leaves, as the protocol's PlaybackState."""
    from foxglove.websocket import PlaybackCommand
    view = playback.request(request.playback_command == PlaybackCommand.Play,
                            request.playback_speed, request.seek_time)
    wake.set()
    return _state_message(view, request.request_id)


def serve_recording(frames: Sequence[Frame], address: str = '127.0.0.1', port: int = 8765,
                    play: bool = False, ready: Optional[Callable[[int], None]] = None,
                    stop: Optional[threading.Event] = None) -> None:
    """Serve ``frames`` with playback controls until ``stop`` is set (or forever).

    ``ready(port)`` is called once the server listens (the port it took: ``port`` 0 picks a
    free one). Raises RuntimeError when the server cannot listen at ``address:port``.
    """
    import foxglove
    from foxglove.websocket import Capability
    playback = Playback(frames)
    wake, stop = threading.Event(), stop or threading.Event()
    context = foxglove.Context()
    server = foxglove.start_server(
        name='pos_live playback', host=address, port=port, context=context,
        capabilities=[Capability.Time],
        server_listener=_listener(playback, wake),
        playback_time_range=(playback.start_ns, playback.end_ns))
    channels = SdkChannels(context)
    try:
        if play:
            playback.request(True, 1.0)
        server.broadcast_time(playback.start_ns)
        if ready is not None:
            ready(server.port)
        while not stop.is_set():
            due, position, ended = playback.due()
            for frame in due:
                channels.publish(frame)
            if due or ended:
                server.broadcast_time(position)
            if ended:
                server.broadcast_playback_state(_state_message(playback.view(), None))
            wake.wait(TICK_S)
            wake.clear()
    finally:
        channels.close()
        server.stop()


def _arguments(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog='serve_recording',
        description='Serve a recording to Foxglove (WebSocket) with play, pause, speed and '
                    'seek: the live view\'s channels, as the live bridge serves a run.')
    parser.add_argument('bag', help='The recording (bag directory or .mcap file)')
    parser.add_argument('--address', default='127.0.0.1',
                        help='Address to listen on (default 127.0.0.1: this host only)')
    parser.add_argument('--port', type=int, default=8765,
                        help='TCP port (default 8765; 0: a free one)')
    parser.add_argument('--every-steps', type=int, default=DEFAULT_EVERY_STEPS,
                        help=f'Keep the steps that are multiples of this (default '
                             f'{DEFAULT_EVERY_STEPS}, as the live bridge; 1: every step)')
    parser.add_argument('--play', action='store_true',
                        help='Start playing at once (default: paused at the first frame)')
    return parser.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    arguments = _arguments(argv)

    def refuse(text: str) -> int:
        print(f'serve_recording: {text}', file=sys.stderr, flush=True)
        return EXIT_BAD_INPUT

    if arguments.every_steps < 1:
        return refuse(f'--every-steps = {arguments.every_steps}: must be >= 1')
    if not 0 <= arguments.port <= 65535:
        return refuse(f'--port = {arguments.port}: must be 0 .. 65535')
    try:
        frames: List[Frame] = export_frames(arguments.bag, arguments.every_steps)
    except BagError as error:
        return refuse(str(error))
    if not frames:
        return refuse(f'{arguments.bag}: the recording holds no sample of the run')

    def ready(port: int) -> None:
        span_s = (frames[-1].log_time_ns - frames[0].log_time_ns) / 1e9
        print(f'serve_recording: serving {len(frames)} messages ({span_s:.3f} s of the run) '
              f'on ws://{arguments.address}:{port}, '
              f"{'playing' if arguments.play else 'paused'}", flush=True)

    try:
        serve_recording(frames, arguments.address, arguments.port, arguments.play, ready)
    except RuntimeError as error:
        return refuse(f'--address {arguments.address!r} --port {arguments.port}: cannot '
                      f'serve there ({error})')
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
