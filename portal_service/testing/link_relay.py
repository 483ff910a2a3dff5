"""A cuttable link for tests: a Unix-socket listener whose connections are relayed to a TCP
port on 127.0.0.1, in both directions, until :meth:`LinkRelay.cut`.

It stands for the network between two hosts. A process in its own network namespace (no
interface but a down loopback) reaches the host only through the socket file, so it is as far
away as another machine without any address but 127.0.0.1 being used. ``cut`` behaves like a
pulled cable rather than a closed connection: nothing more is forwarded either way, the
sockets stay open (no FIN, no RST), and new connections are refused, so each side only finds
out when its Zenoh lease runs out.
"""

from __future__ import annotations

import os
import socket
import sys
import threading


def isolated_worker_argv(scenario: list[str], robot: str, worker_id: str, socket_path: str) -> list[str]:
    """``portal worker`` in a network namespace of its own (``unshare --net``: no interface but a
    down loopback), a Zenoh client whose only way out is the Unix socket of a :class:`LinkRelay`."""
    return ["unshare", "--net", sys.executable, "-m", "workers", *scenario, "--robot", robot,
            "--id", worker_id, "--mode", "client", "--connect", f"unixsock-stream/{socket_path}"]


class LinkRelay:
    def __init__(self, path: str, port: int, cut_after: bytes | None = None):
        """Relay ``path`` (a Unix socket) to ``127.0.0.1:port``. With ``cut_after``, the link is
        cut right after the first chunk towards the Unix side that contains those bytes has been
        delivered (e.g. a message type name, to cut while that message is being worked on)."""
        self.path = path
        self.port = port
        self.cut_after = cut_after
        self.cut_event = threading.Event()
        self.forwarded = {"to_unix": 0, "to_tcp": 0}
        self._held: list[socket.socket] = []
        self._lock = threading.Lock()
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._listener.bind(path)
        self._listener.listen(8)
        threading.Thread(target=self._accept, daemon=True).start()

    def cut(self) -> None:
        if self.cut_event.is_set():
            return
        self.cut_event.set()
        try:
            self._listener.close()
            os.unlink(self.path)
        except OSError:
            pass

    def close(self) -> None:
        self.cut()
        with self._lock:
            for s in self._held:
                try:
                    s.close()
                except OSError:
                    pass

    def _accept(self) -> None:
        while not self.cut_event.is_set():
            try:
                inner, _ = self._listener.accept()
            except OSError:
                return
            if self.cut_event.is_set():
                inner.close()
                return
            outer = socket.create_connection(("127.0.0.1", self.port))
            with self._lock:
                self._held += [inner, outer]
            threading.Thread(target=self._pump, args=(outer, inner, "to_unix"), daemon=True).start()
            threading.Thread(target=self._pump, args=(inner, outer, "to_tcp"), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, direction: str) -> None:
        tail = b""
        while not self.cut_event.is_set():
            try:
                chunk = src.recv(65536)
            except OSError:
                return
            if not chunk or self.cut_event.is_set():
                return  # after a cut the bytes are lost, like on a pulled cable
            try:
                dst.sendall(chunk)
            except OSError:
                return
            self.forwarded[direction] += len(chunk)
            if self.cut_after and direction == "to_unix":
                window = tail + chunk
                if self.cut_after in window:
                    self.cut()
                    return
                tail = window[-len(self.cut_after):]
