"""A minimal client of the Foxglove WebSocket protocol on the standard library (it offers the
protocol's names old and new, ``foxglove.sdk.v1`` and ``foxglove.websocket.v1``: the same
protocol; foxglove-sdk's server accepts only the new name), for the Python tests of the live view: it connects, reads the server's
``serverInfo`` and ``advertise`` messages, subscribes and reads message data. The node tests
use the protocol's own client (``@foxglove/ws-protocol``) against the same server."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time

SUBPROTOCOLS = "foxglove.sdk.v1, foxglove.websocket.v1"
MESSAGE_DATA = 0x01


class FoxgloveWsClient:
    def __init__(self, port: int, host: str = "127.0.0.1", timeout: float = 10.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        request = (f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                   f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                   f"Sec-WebSocket-Protocol: {SUBPROTOCOLS}\r\n\r\n")
        self.sock.sendall(request.encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise ConnectionError("closed during the handshake")
            head += chunk
        head, self._buffer = head.split(b"\r\n\r\n", 1)
        status = head.split(b"\r\n", 1)[0]
        if b" 101 " not in status:
            raise ConnectionError(f"handshake refused: {status!r}")
        self.headers = head.decode(errors="replace")
        self.channels: dict[int, dict] = {}
        self.server_info: dict | None = None
        self._next_sub = 1
        self.subscriptions: dict[int, int] = {}  # subscription id -> channel id

    def _read(self, n: int) -> bytes:
        while len(self._buffer) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("connection closed")
            self._buffer += chunk
        out, self._buffer = self._buffer[:n], self._buffer[n:]
        return out

    def frame(self) -> tuple[int, bytes]:
        """One whole message (opcode, payload); control frames are answered or skipped."""
        data, first_opcode = b"", None
        while True:
            b0, b1 = self._read(2)
            opcode, fin, length = b0 & 0x0F, b0 & 0x80, b1 & 0x7F
            if length == 126:
                (length,) = struct.unpack(">H", self._read(2))
            elif length == 127:
                (length,) = struct.unpack(">Q", self._read(8))
            payload = self._read(length)
            if opcode == 0x9:  # ping
                self._send(0xA, payload)
                continue
            if opcode in (0x8, 0xA):
                if opcode == 0x8:
                    raise ConnectionError("server closed the connection")
                continue
            first_opcode = opcode if first_opcode is None else first_opcode
            data += payload
            if fin:
                return first_opcode, data

    def _send(self, opcode: int, payload: bytes) -> None:
        mask = os.urandom(4)
        header = bytes([0x80 | opcode])
        n = len(payload)
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 65536:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def send_json(self, value: dict) -> None:
        self._send(0x1, json.dumps(value).encode())

    def subscribe(self, channel_id: int) -> int:
        sub = self._next_sub
        self._next_sub += 1
        self.subscriptions[sub] = channel_id
        self.send_json({"op": "subscribe", "subscriptions": [{"id": sub, "channelId": channel_id}]})
        return sub

    def next_event(self, deadline: float):
        """("advertise", channels) | ("message", channel, log_time, payload) | other JSON ops."""
        self.sock.settimeout(max(deadline - time.monotonic(), 0.01))
        opcode, data = self.frame()
        if opcode == 0x1:
            value = json.loads(data)
            if value.get("op") == "serverInfo":
                self.server_info = value
            elif value.get("op") == "advertise":
                for channel in value["channels"]:
                    self.channels[channel["id"]] = channel
                return ("advertise", value["channels"])
            return (value.get("op"), value)
        if data[0] == MESSAGE_DATA:
            sub, log_time = struct.unpack_from("<IQ", data, 1)
            return ("message", self.channels[self.subscriptions[sub]], log_time, data[13:])
        return ("binary", data)

    def close(self) -> None:
        try:
            self._send(0x8, b"")
        except OSError:
            pass
        self.sock.close()
