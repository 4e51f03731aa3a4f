"""A client of the Foxglove WebSocket protocol, written against its published spec
(foxglove/ws-protocol; the SDK 0.30 speaks subprotocol ``foxglove.sdk.v1``) with
``websockets``, for the live view's tests: serverInfo, advertise, subscribe, messageData,
time, status, parameter values, and ``foxglove.Log`` decoded from protobuf by hand."""

import asyncio
import json
import socket
import struct
import time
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
        self.messages = defaultdict(list)       # topic -> [(log time, decoded)]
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
            topic, payload = self.subscriptions[subscription], message[13:]
            decoded = (decode_log(payload) if topic == EVENTS_CHANNEL
                       else json.loads(payload))
            self.messages[topic].append((log_time, decoded))
        elif message[0] == 0x02:
            self.times.append(struct.unpack_from('<Q', message, 1)[0])

    async def read_until(self, condition, timeout: float):
        """Read until ``condition()`` holds; False if ``timeout`` s passed without it."""
        deadline = time.monotonic() + timeout
        while not condition():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            try:
                self.handle(await asyncio.wait_for(self.ws.recv(), remaining))
            except asyncio.TimeoutError:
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

    def last_step(self, topic: str = '/live/tilt') -> int:
        return self.messages[topic][-1][1]['step'] if self.messages[topic] else -1

    def data_count(self) -> int:
        return sum(len(items) for topic, items in self.messages.items())
