"""A client of the Foxglove WebSocket protocol, written against its published spec
(foxglove/ws-protocol; the SDK 0.30 speaks subprotocol ``foxglove.sdk.v1``) with
``websockets``, for the live view's tests: serverInfo, advertise, subscribe, messageData,
time, status, parameter values, and ``foxglove.Log`` decoded from protobuf by hand."""

import asyncio
import json
import socket
import struct
from collections import defaultdict

import websockets

from pos_live.channels import CHANNELS, EVENTS_CHANNEL

__all__ = ['Client', 'decode_log', 'SUBPROTOCOL', 'TOPICS']

SUBPROTOCOL = 'foxglove.sdk.v1'
TOPICS = sorted(CHANNELS) + [EVENTS_CHANNEL]


def _varint(data: bytes, at: int):
    value = shift = 0
    while True:
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            return value, at


def decode_log(data: bytes) -> dict:
    """A ``foxglove.Log`` from its protobuf encoding (the wire format by hand: field 1
    timestamp {1 seconds, 2 nanos}, 2 level, 3 message, 4 name)."""
    fields, at = {}, 0
    while at < len(data):
        key, at = _varint(data, at)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, at = _varint(data, at)
        elif wire == 2:
            size, at = _varint(data, at)
            value, at = data[at:at + size], at + size
        elif wire == 5:
            value, at = struct.unpack_from('<I', data, at)[0], at + 4
        else:
            raise AssertionError(f'wire type {wire} in a foxglove.Log')
        fields[number] = value
    stamp = decode_log_timestamp(fields.get(1, b''))
    return {'timestamp': stamp, 'level': fields.get(2, 0),
            'message': fields.get(3, b'').decode(), 'name': fields.get(4, b'').decode()}


def decode_log_timestamp(data: bytes):
    values, at = {1: 0, 2: 0}, 0
    while at < len(data):
        key, at = _varint(data, at)
        values[key >> 3], at = _varint(data, at)
    return values[1], values[2]


class Client:
    """A Foxglove WebSocket client: serverInfo, advertise, subscribe, messageData (opcode 1:
    uint32 subscription id, uint64 log time, payload), time (opcode 2), status, parameters."""

    def __init__(self, name: str):
        self.name = name
        self.channels = {}                      # channel id -> advertised channel
        self.subscriptions = {}                 # subscription id -> topic
        # Data messages are kept as they came and decoded when first looked at: a client that
        # decodes each JSON message as it reads falls behind the bridge on a loaded machine.
        self._raw = defaultdict(list)           # topic -> [(log time, payload)], not decoded
        self._decoded = defaultdict(list)       # topic -> [(log time, decoded)]
        self._last_step = {}                    # topic -> (raw messages seen, last step)
        self.times, self.statuses, self.parameter_values = [], [], []
        self.info = None
        self.closed = False

    async def open(self, port: int, receive_buffer: int = 0):
        sock = None
        if receive_buffer:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
            sock.connect(('127.0.0.1', port))
        self.ws = await websockets.connect(
            f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL], sock=sock, max_size=None,
            ping_interval=None, max_queue=4 if receive_buffer else 1 << 20)
        assert self.ws.subprotocol == SUBPROTOCOL
        while set(TOPICS) - {c['topic'] for c in self.channels.values()}:
            self.handle(await asyncio.wait_for(self.ws.recv(), 60))
        by_topic = {c['topic']: c for c in self.channels.values()}
        self.subscriptions = {index: topic for index, topic in enumerate(TOPICS, 1)}
        await self.send({'op': 'subscribe', 'subscriptions': [
            {'id': index, 'channelId': by_topic[topic]['id']}
            for index, topic in self.subscriptions.items()]})

    async def send(self, message: dict):
        await self.ws.send(json.dumps(message))

    def handle(self, message):
        if isinstance(message, str):
            document = json.loads(message)
            op = document['op']
            if op == 'serverInfo':
                self.info = document
            elif op == 'advertise':
                self.channels.update({c['id']: c for c in document['channels']})
            elif op == 'status':
                self.statuses.append(document)
            elif op == 'parameterValues':
                self.parameter_values.append(document)
            return
        if message[0] == 0x01:
            subscription, log_time = struct.unpack_from('<IQ', message, 1)
            self._raw[self.subscriptions[subscription]].append((log_time, message[13:]))
        elif message[0] == 0x02:
            self.times.append(struct.unpack_from('<Q', message, 1)[0])

    async def read_until(self, condition, timeout: float):
        """Read until ``condition()`` holds; False if ``timeout`` s passed without it."""
        try:
            async with asyncio.timeout(timeout):     # one timer, not a task per message
                while not condition():
                    self.handle(await self.ws.recv())
        except TimeoutError:
            return False
        except websockets.ConnectionClosed:
            self.closed = True
            return condition()
        return True

    async def drain(self, quiet_s: float):
        """Read until nothing came for ``quiet_s`` (or the server closed the connection)."""
        while True:
            try:
                self.handle(await asyncio.wait_for(self.ws.recv(), quiet_s))
            except asyncio.TimeoutError:
                return
            except websockets.ConnectionClosed:
                self.closed = True
                return

    @property
    def messages(self) -> dict:
        """topic -> [(log time, decoded message)], everything received so far."""
        for topic, raw in self._raw.items():
            decode = decode_log if topic == EVENTS_CHANNEL else json.loads
            self._decoded[topic].extend((log_time, decode(payload)) for log_time, payload in raw)
            raw.clear()
        self._last_step.clear()           # its keys count raw messages, none left
        return self._decoded

    def last_step(self, topic: str = '/live/tilt') -> int:
        """The step of the last message received on ``topic`` (-1 before any)."""
        raw = self._raw[topic]
        if raw:
            seen = len(raw)
            if self._last_step.get(topic, (0, -1))[0] != seen:
                self._last_step[topic] = seen, json.loads(raw[-1][1])['step']
            return self._last_step[topic][1]
        decoded = self._decoded[topic]
        return decoded[-1][1]['step'] if decoded else -1

    def data_count(self) -> int:
        return sum(len(items) for items in self.messages.values())
