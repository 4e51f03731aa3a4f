"""The live bridge's cost to the lockstep loop, and the export's time (``make bench-live``).

Round by round: the ping-pong, the 4 s MVSTC circle through the nodes without the bridge;
the ping-pong again, the same run with a bridge (``live_every_steps`` 10) and a WebSocket
client subscribed to every channel (the SDK drops what nobody subscribes to, so an
unsubscribed bridge would cost nothing). A round's figure is its ratio with the bridge over
its ratio without (each run's steps/s over the ping-pong measured just before it, as
``make bench``'s ``lockstep_ratio_mvstc``); the goal is >= 0.95. Then ``export_foxglove`` of
the last round's bag: goal <= 5 s. Prints ``figure NAME VALUE UNIT GOAL`` lines.
"""

import argparse
import asyncio
import contextlib
import json
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402  (tools/bench.py: the ping-pong, the lockstep run, the figures)

ROOT = bench.ROOT
BRIDGE = ROOT / 'install' / 'pos_live' / 'lib' / 'pos_live' / 'live_bridge'
EXPORT = ROOT / 'install' / 'pos_live' / 'lib' / 'pos_live' / 'export_foxglove'
EXPERIMENT = 'config/experiments/circle_mvstc.yaml'


def subscriber(port: int, stop: threading.Event, counts: dict) -> None:
    """A Foxglove WebSocket client subscribed to every channel, reading until ``stop``."""
    import websockets

    async def run():
        async with websockets.connect(f'ws://127.0.0.1:{port}', max_size=None,
                                      subprotocols=['foxglove.sdk.v1']) as ws:
            channels = []
            while not stop.is_set():
                try:
                    message = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    return
                if isinstance(message, str):
                    document = json.loads(message)
                    if document['op'] == 'advertise':
                        new = [c['id'] for c in document['channels']]
                        channels += new
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                            {'id': cid, 'channelId': cid} for cid in new]}))
                elif message[0] == 1:
                    counts['messages'] = counts.get('messages', 0) + 1
    asyncio.run(run())


@contextlib.contextmanager
def bridge_with_client(runs: Path, tag: str, parameters=()):
    """A live bridge (its own process, ``port:=0`` and the ROS ``parameters`` given as
    'name:=value' strings) with a WebSocket client subscribed to every channel, for the
    duration of the block; yields the client's counts (``messages``)."""
    log = runs / f'bridge{tag}.log'
    arguments = ['--ros-args', '-p', 'port:=0']
    for parameter in parameters:
        arguments += ['-p', parameter]
    with open(log, 'wb') as output:
        bridge = subprocess.Popen([str(BRIDGE), *arguments],
                                  stdout=output, stderr=subprocess.STDOUT,
                                  env=bench._environment(), start_new_session=True)
    stop, counts, client = threading.Event(), {}, None
    try:
        deadline = time.monotonic() + 60
        while not (match := re.search(r'ws://127\.0\.0\.1:(\d+)', log.read_text())):
            if bridge.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f'the bridge did not start: {log.read_text()}')
            time.sleep(0.1)
        client = threading.Thread(target=subscriber, args=(int(match.group(1)), stop, counts))
        client.start()
        yield counts
    finally:
        stop.set()
        if client is not None:
            client.join(timeout=30)
        bridge.send_signal(signal.SIGINT)
        bridge.wait(timeout=30)


def live_round(runs: Path, tag: str) -> dict:
    """One 4 s run with the bridge and a subscribed client; its summary."""
    with bridge_with_client(runs, tag) as counts:
        summary = bench.lockstep(EXPERIMENT, 4.0, runs, tag=tag)
    summary['live_messages'] = counts.get('messages', 0)
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--round-trips', type=int, default=3000)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='bench-live-') as directory:
        runs = Path(directory)
        rounds = []
        for index in range(args.rounds):
            limit = bench.pingpong(args.round_trips, serialized=False)
            plain = bench.lockstep(EXPERIMENT, 4.0, runs, tag=f'-plain-{index}')
            plain_ratio = plain['steps'] / plain['processes']['plant']['wall_time_s'] / limit
            limit_live = bench.pingpong(args.round_trips, serialized=False)
            live = live_round(runs, f'-live-{index}')
            live_ratio = live['steps'] / live['processes']['plant']['wall_time_s'] / limit_live
            rounds.append((live_ratio / plain_ratio, live_ratio, plain_ratio, live))
            print(f'  round {index + 1}/{args.rounds}: ratio {plain_ratio:.3f} without the '
                  f'bridge, {live_ratio:.3f} with it ({live["live_messages"]} messages to '
                  f'the client): {live_ratio / plain_ratio:.3f}', flush=True)
        rounds.sort(key=lambda entry: entry[0])
        over, live_ratio, plain_ratio, _ = rounds[len(rounds) // 2]
        bench.figure('lockstep_ratio_mvstc_live', live_ratio, '',
                     f'the median round of {args.rounds}')
        bench.figure('lockstep_ratio_mvstc_live_over_plain', over, '',
                     '>= 0.95 (the median round; each paired with its run without the bridge)')
        bag = next((runs / f'circle_mvstc-4s-live-{args.rounds - 1}').glob('*/circle_mvstc'))
        start = time.monotonic()
        subprocess.run([str(EXPORT), str(bag), '--output', str(runs / 'export.mcap')],
                       check=True, env=bench._environment(), capture_output=True)
        bench.figure('export_foxglove_s', time.monotonic() - start, 's', '<= 5 (a 4 s run)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
