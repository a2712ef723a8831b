"""Publishing JSON lines: to standard output, a file (flushed line by line) or a UDP address.

``--out`` takes ``-`` (standard output, the default), a file path (``.jsonl``) or ``udp://HOST:PORT``
(one datagram per line, for a robot controller listening on that port).
"""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path
from typing import Any

__all__ = ["Publisher"]


class Publisher:
    """Writes one JSON object per line to ``out`` (see the module); use as a context manager."""

    def __init__(self, out: str | None = None):
        self.out = out or "-"
        self.lines = 0
        self._sock = None
        self._file: Any = None  # a text stream, unless the output is UDP
        if self.out == "-":
            self._file, self._close = sys.stdout, False
        elif self.out.startswith("udp://"):
            host, _, port = self.out[len("udp://"):].rpartition(":")
            if not host or not port.isdigit() or not 0 < int(port) <= 65535:
                raise ValueError(f"--out {self.out!r}: expected udp://HOST:PORT, e.g. udp://127.0.0.1:9800")
            self._addr = (host, int(port))
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        else:
            path = Path(self.out)
            if path.is_dir():
                raise ValueError(f"--out {self.out!r}: is a directory; expected a .jsonl file, '-' or udp://HOST:PORT")
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file, self._close = path.open("w", encoding="utf-8"), True

    def publish(self, message: dict) -> None:
        line = json.dumps(message, allow_nan=False, separators=(",", ":"))
        if self._sock is not None:
            self._sock.sendto(line.encode(), self._addr)
        else:
            self._file.write(line + "\n")
            self._file.flush()
        self.lines += 1

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
        elif self._close:
            self._file.close()

    def __enter__(self) -> "Publisher":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
