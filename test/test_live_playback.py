"""A recording served with Foxglove's playback controls (``serve_recording``): the player's
arithmetic on a hand-driven clock, and a WebSocket client (written against the protocol's
published binary layouts) playing, seeking and reaching the end of a recording, with what
arrives equal to what the export writes."""

import asyncio
import socket
import struct
import threading

import numpy as np
import pytest

from pos_live.channels import Frame
from pos_live.export import export_frames
from pos_live.playback import ENDED, PAUSED, PLAYING, Playback, main, serve_recording
from recordings import write_recording
from foxglove_client import Client

PLAYBACK_CONTROL_REQUEST = 0x03     # client binary opcode
PLAYBACK_STATE = 0x05               # server binary opcode
STATUS_NAMES = {0: PLAYING, 1: PAUSED, 3: ENDED}   # 2 is Buffering, which the player never is


class FakeClock:
    def __init__(self):
        self.now = 1_000_000

    def __call__(self) -> int:
        return self.now


def _frames(times):
    return [Frame('/live/tilt', t, {'step': index}) for index, t in enumerate(times)]


def test_if_played_then_frames_come_due_at_speed_times_the_clock_each_once():
    clock = FakeClock()
    playback = Playback(_frames([100, 200, 300, 400, 500]), clock)
    assert playback.due() == ([], 100, False)               # paused at the first frame
    view = playback.request(True, 2.0)
    assert (view.status, view.position_ns, view.speed) == (PLAYING, 100, 2.0)
    frames, position, ended = playback.due()
    assert [f.log_time_ns for f in frames] == [100] and position == 100 and not ended
    clock.now += 75                                         # 150 ns of the run at 2x
    frames, position, _ = playback.due()
    assert [f.log_time_ns for f in frames] == [200] and position == 250
    assert playback.due()[0] == []                          # nothing twice
    view = playback.request(False, 0.0)                     # pause; speed <= 0 keeps 2x
    assert (view.status, view.position_ns, view.speed) == (PAUSED, 250, 2.0)
    clock.now += 10_000
    assert playback.due() == ([], 250, False)
    playback.request(True, 1.0)
    clock.now += 150                                        # 250 + 150 = 400
    assert [f.log_time_ns for f in playback.due()[0]] == [300, 400]
    clock.now += 1_000
    frames, position, ended = playback.due()
    assert [f.log_time_ns for f in frames] == [500] and position == 500 and ended
    assert playback.view().status == ENDED and playback.due() == ([], 500, False)
    view = playback.request(True, 1.0)                      # play after the end: again
    assert (view.status, view.position_ns) == (PLAYING, 100)
    assert [f.log_time_ns for f in playback.due()[0]] == [100]


def test_if_a_seek_comes_then_the_next_frame_is_the_first_at_or_after_it_clamped():
    clock = FakeClock()
    playback = Playback(_frames([100, 200, 300, 400]), clock)
    view = playback.request(True, 1.0, seek_ns=250)
    assert (view.status, view.position_ns, view.did_seek) == (PLAYING, 250, True)
    assert playback.due()[0] == []
    clock.now += 50
    assert [f.log_time_ns for f in playback.due()[0]] == [300]
    view = playback.request(False, 1.0, seek_ns=0)          # back before the start
    assert (view.status, view.position_ns) == (PAUSED, 100)
    playback.request(True, 1.0)
    assert [f.log_time_ns for f in playback.due()[0]] == [100]
    view = playback.request(True, 1.0, seek_ns=10**9)       # past the end
    assert view.position_ns == 400 and [f.log_time_ns for f in playback.due()[0]] == [400]
    with pytest.raises(ValueError):
        Playback([], clock)


def _request(play: bool, speed: float, seek_ns, request_id: str) -> bytes:
    """The protocol's PlaybackControlRequest: opcode, command (0 play, 1 pause), speed
    (float32), had_seek, seek time (uint64), request id (uint32 length + UTF-8)."""
    rid = request_id.encode()
    return (struct.pack('<BBfBQI', PLAYBACK_CONTROL_REQUEST, 0 if play else 1, speed,
                        seek_ns is not None, seek_ns or 0, len(rid)) + rid)


class PlaybackClient(Client):
    """The live bridge's test client, also reading PlaybackState (opcode 5: status, current
    time uint64, speed float32, did_seek, request id)."""

    def __init__(self, name):
        super().__init__(name)
        self.states = []

    def handle(self, message):
        if not isinstance(message, str) and message[0] == PLAYBACK_STATE:
            status, current, speed, did_seek, length = struct.unpack_from('<BQfBI', message, 1)
            request_id = bytes(message[19:19 + length]).decode()
            self.states.append((STATUS_NAMES[status], current, speed, bool(did_seek),
                                request_id))
            return
        super().handle(message)

    def data(self):
        return sorted((t, topic, m['step']) for topic, items in self.messages.items()
                      for t, m in items)


@pytest.fixture(scope='module')
def served(tmp_path_factory):
    """A 0.3 s recording (3,000 steps at 10 kHz), served on a free port in this process.
    Played at 5x: a 10 ms tick then carries 250 messages, well inside the server's 1,024
    per client (at 20x one tick's 1,000 would come near it, and the SDK drops the oldest)."""
    steps = 3000
    t = np.arange(steps) * 1e-4
    theta = np.column_stack([1e-4 * np.sin(2 * np.pi * 5 * t), 1e-4 * np.cos(2 * np.pi * 5 * t)])
    bag = write_recording(tmp_path_factory.mktemp('playback') / 'run', theta, theta + 1e-7,
                          theta * 1e4, block_steps=500)
    frames = export_frames(bag)
    ports, stop = [], threading.Event()
    thread = threading.Thread(target=serve_recording, args=(frames,),
                              kwargs={'port': 0, 'ready': ports.append, 'stop': stop},
                              daemon=True)
    thread.start()
    for _ in range(500):
        if ports:
            break
        thread.join(0.01)
    assert ports, 'the server did not start'
    yield frames, ports[0]
    stop.set()
    thread.join(10)


async def _play(port, requests):
    client = PlaybackClient('player')
    await client.open(port)
    for request, until in requests:
        await client.ws.send(request)
        assert await client.read_until(lambda u=until: u(client), 30), client.states
    # The end's state (control plane) may overtake the last data (data plane): read on.
    await client.drain(0.3)
    await client.ws.close()
    return client


def test_if_a_client_plays_the_recording_then_it_gets_the_exports_frames_and_the_end(served):
    frames, port = served

    def ended(client):
        return any(state[0] == ENDED for state in client.states)

    client = asyncio.run(_play(port, [(_request(True, 5.0, None, 'go'), ended)]))
    assert 'playbackControl' in client.info['capabilities'], client.info['capabilities']
    assert client.info['capabilities'] and 'time' in client.info['capabilities']
    first = client.states[0]
    assert first[0] == PLAYING and first[2] == 5.0 and first[4] == 'go'
    assert client.states[-1][:2] == (ENDED, frames[-1].log_time_ns)
    assert client.data() == sorted((f.log_time_ns, f.topic, f.payload['step'])
                                   for f in frames if f.topic in client.subscriptions.values())
    assert client.times == sorted(client.times) and client.times[-1] == frames[-1].log_time_ns


def test_if_a_client_seeks_then_the_data_start_at_the_seek_and_the_state_says_so(served):
    frames, port = served
    middle = frames[len(frames) // 2].log_time_ns

    def ended(client):
        return any(state[0] == ENDED for state in client.states)

    client = asyncio.run(_play(port, [
        (_request(False, 1.0, middle, 'seek'), lambda c: any(s[4] == 'seek' for s in c.states)),
        (_request(True, 5.0, None, 'go'), ended)]))
    seek = next(state for state in client.states if state[4] == 'seek')
    assert seek[:2] == (PAUSED, middle) and seek[3] is True
    data = client.data()
    assert data[0][0] >= middle
    assert data == sorted((f.log_time_ns, f.topic, f.payload['step']) for f in frames
                          if f.log_time_ns >= middle and f.topic in client.subscriptions.values())


@pytest.mark.parametrize('arguments, expected', [
    (['{missing}'], 'serve_recording: '),
    (['{bag}', '--every-steps', '0'], 'serve_recording: --every-steps = 0: must be >= 1'),
    (['{bag}', '--port', '70000'], 'serve_recording: --port = 70000: must be 0 .. 65535'),
    (['{bag}', '--port', '{taken}'], "serve_recording: --address '127.0.0.1' --port "),
])
def test_if_the_input_is_bad_then_one_line_names_it_and_the_exit_is_2(tmp_path, capsys,
                                                                       arguments, expected):
    bag = write_recording(tmp_path / 'run', np.zeros((10, 2)), np.zeros((10, 2)),
                          np.zeros((10, 2)))
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        argv = [a.format(bag=bag, missing=tmp_path / 'none', taken=taken.getsockname()[1])
                for a in arguments]
        assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(expected), lines
    assert captured.out == ''
