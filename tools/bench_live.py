"""The live bridge's cost to the lockstep loop, and the export's time (``make bench-live``).

Rounds of two runs of the 4 s MVSTC circle through the nodes, each after a ping-pong: one
without the bridge, one with it as the suite starts it (the experiment's ``nodes.live``
entry: nice 10, ``live_every_steps`` 10) and a WebSocket client subscribed to every channel
(the SDK drops what nobody subscribes to, so an unsubscribed bridge would cost nothing);
odd rounds run the bridge first. A round's figure is its steps/s with the bridge over its
steps/s without; the goal for the median round is >= 0.95. Then ``export_foxglove`` of the
last round's bag: goal <= 5 s. Prints ``figure NAME VALUE UNIT GOAL`` lines.
"""

import argparse
import asyncio
import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench  # noqa: E402  (tools/bench.py: the ping-pong, the lockstep run, the figures)

ROOT = bench.ROOT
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


def live_experiment(directory: Path) -> Path:
    """The MVSTC circle written under ``directory`` with the live bridge as its
    ``nodes.live`` entry on a free port (the suite's defaults otherwise: nice 10, every 10
    steps) and its params files made absolute; the same name, so its bag is found alike."""
    document = yaml.safe_load((ROOT / EXPERIMENT).read_text())
    nodes = document['experiment']['nodes']
    for node in nodes.values():
        files = node['params_file']
        node['params_file'] = ([str(ROOT / f) for f in files] if isinstance(files, list)
                               else str(ROOT / files))
    nodes['live'] = {'package': 'pos_live', 'executable': 'live_bridge',
                     'node_name': 'live_bridge', 'parameters': {'port': 0}}
    path = directory / 'live' / Path(EXPERIMENT).name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(document))
    return path


def watch_bridge(directory: Path, process, counts: dict, run: str = '*'):
    """Once the run ``run`` (a glob of its directory's name) under ``directory`` serves
    Foxglove (its bridge's log line names the port), a client subscribed to every channel,
    counting into ``counts``; returns the function that stops it (after the run)."""
    stop, client = threading.Event(), None
    deadline = time.monotonic() + 120
    while client is None and process.poll() is None and time.monotonic() < deadline:
        for log in directory.glob(f'{run}/logs/live.log'):
            match = re.search(r'serving Foxglove on ws://127\.0\.0\.1:(\d+)',
                              log.read_text(errors='replace'))
            if match:
                client = threading.Thread(target=subscriber,
                                          args=(int(match.group(1)), stop, counts))
                client.start()
                break
        else:
            time.sleep(0.05)

    def finish() -> None:
        stop.set()
        if client is not None:
            client.join(timeout=30)
    return finish


def live_round(runs: Path, experiment: Path, tag: str) -> dict:
    """One 4 s run of ``experiment`` (:func:`live_experiment`) watched by a subscribed
    client; its summary, with ``live_messages``, the data messages the client got."""
    counts: dict = {}
    summary = bench.lockstep(str(experiment), 4.0, runs, tag=tag,
                             watcher=lambda output, process: watch_bridge(output, process,
                                                                          counts))
    summary['live_messages'] = counts.get('messages', 0)
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=5)
    parser.add_argument('--round-trips', type=int, default=3000)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='bench-live-') as directory:
        runs = Path(directory)
        experiment = live_experiment(runs)
        rounds = []
        for index in range(args.rounds):
            # Odd rounds run the bridge first: a drift of the machine's speed within a round
            # then counts against each side equally often.
            order = ('plain', 'live') if index % 2 == 0 else ('live', 'plain')
            rates = {}
            for kind in order:
                limit = bench.pingpong(args.round_trips, serialized=False)
                summary = (bench.lockstep(EXPERIMENT, 4.0, runs, tag=f'-plain-{index}')
                           if kind == 'plain' else live_round(runs, experiment,
                                                              f'-live-{index}'))
                rates[kind] = (summary['steps'] / summary['processes']['plant']['wall_time_s'],
                               limit, summary)
            (plain, _, _), (live, live_limit, summary) = rates['plain'], rates['live']
            # The pair's figure is its two rates' ratio: the same work a minute apart. (Over
            # each one's ping-pong it would add the two ping-pongs' noise, several per cent,
            # and the lockstep rate does not follow the ping-pong's.)
            rounds.append((live / plain, live / live_limit))
            print(f'  round {index + 1}/{args.rounds} ({" then ".join(order)}): '
                  f'{plain:.0f} steps/s without the bridge, {live:.0f} with it '
                  f'({summary["live_messages"]} messages to the client): '
                  f'{live / plain:.3f}', flush=True)
        rounds.sort(key=lambda entry: entry[0])
        over, live_ratio = rounds[len(rounds) // 2]
        bench.figure('lockstep_ratio_mvstc_live', live_ratio, '',
                     f'the median round of {args.rounds}, over its ping-pong')
        bench.figure('lockstep_ratio_mvstc_live_over_plain', over, '',
                     f'>= 0.95 (the median of {args.rounds} rounds, each its steps/s over '
                     f'the run without the bridge beside it; lowest {rounds[0][0]:.3f}, '
                     f'highest {rounds[-1][0]:.3f})')
        bag = next((runs / f'circle_mvstc-4s-live-{args.rounds - 1}').glob('*/circle_mvstc'))
        start = time.monotonic()
        subprocess.run([str(EXPORT), str(bag), '--output', str(runs / 'export.mcap')],
                       check=True, env=bench._environment(), capture_output=True)
        bench.figure('export_foxglove_s', time.monotonic() - start, 's', '<= 5 (a 4 s run)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
