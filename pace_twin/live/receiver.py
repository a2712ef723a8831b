"""Receiving the MVN stream: reassembly, ordering, counters, a bounded queue and the UDP socket.

Three layers, each usable alone:

* :class:`StreamAssembler` (no socket, no thread): datagram bytes in, :class:`StreamSample` out, in
  sample-counter order. It reassembles multi-datagram samples by sample counter, selects one segment,
  converts it to the project's frame (:mod:`pace_twin.live.frames`), holds a sample back while an
  earlier one may still arrive (until a sample ``reorder_window`` counters newer has come; at the
  stream's start too, so a first sample overtaken by its successor is not lost), and counts what it skips:
  foreign traffic, malformed datagrams, other MVN message types, other characters, duplicates, late
  samples (older than one already released), incomplete samples and gaps (missing sample counters).
  Nothing a datagram holds can make it raise.
* :class:`SampleQueue`: a bounded FIFO; when full, the oldest sample is dropped and counted, so a slow
  consumer never grows memory.
* :class:`UdpReceiver`: a thread reading a UDP socket into the assembler and the queue.
"""

from __future__ import annotations

import collections
import socket
import threading
import time
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

from pace_twin.live.frames import WorkcellTransform, to_project
from pace_twin.live.protocol import (
    DEFAULT_PORT,
    POSE_TYPES,
    Datagram,
    ForeignDatagram,
    ProtocolError,
    decode_datagram,
    point_segment,
    segment_id,
)

__all__ = ["StreamSample", "Gap", "Counters", "StreamAssembler", "SampleQueue", "UdpReceiver"]


class StreamSample(NamedTuple):
    """One complete sample of the selected segment.

    ``position`` (3,) float64 m in the workcell frame; ``t`` = time code / 1000 (s);
    ``received_ns``: ``time.perf_counter_ns()`` when its last datagram arrived.
    """

    sample_counter: int
    time_code_ms: int
    t: float
    position: np.ndarray
    received_ns: int


class Gap(NamedTuple):
    """Sample counters ``first .. last`` (inclusive) never released (lost, or too late)."""

    first: int
    last: int

    @property
    def missing(self) -> int:
        return self.last - self.first + 1


@dataclass
class Counters:
    """What the receiver saw and skipped (all counts)."""

    datagrams: int = 0
    foreign: int = 0
    malformed: int = 0
    other_messages: int = 0
    other_character: int = 0
    wrong_type: int = 0
    no_segment: int = 0
    duplicates: int = 0
    late: int = 0
    incomplete: int = 0
    samples: int = 0
    gaps: int = 0
    missing_samples: int = 0
    queue_dropped: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


class _Partial:
    __slots__ = ("parts", "last_index", "received_ns")

    def __init__(self):
        self.parts: dict[int, Datagram] = {}
        self.last_index: int | None = None
        self.received_ns = 0


class StreamAssembler:
    """Datagrams -> ordered samples of one segment (see the module docstring).

    Args:
        segment: segment name (``RightHand``, ``left`` ...) of types 01/02; for type 03, the points of
            that segment (the first one listed).
        message_type: the pose type to follow (1, 2 or 3), or None: the first pose type seen.
        units: position units override (``m`` / ``cm``), else the type's default.
        transform: suit -> workcell transform.
        character_id: the character to follow (others are counted and skipped).
        reorder_window: how many samples a sample is held back while an earlier one is missing.
        max_partial: incomplete samples kept at most (the oldest is dropped and counted).
    """

    def __init__(self, segment: str = "RightHand", *, message_type: int | None = None, units: str | None = None,
                 transform: WorkcellTransform | None = None, character_id: int = 0, reorder_window: int = 3,
                 max_partial: int = 16):
        if message_type is not None and message_type not in POSE_TYPES:
            raise ValueError(f"--message-type: expected one of {sorted(POSE_TYPES)}, got {message_type!r}")
        if reorder_window < 0:
            raise ValueError(f"--reorder-window: expected >= 0 samples, got {reorder_window}")
        self.segment = segment_id(segment)
        self.message_type = message_type
        self.units = units
        self.transform = transform or WorkcellTransform()
        self.character_id = int(character_id)
        self.reorder_window = int(reorder_window)
        self.max_partial = int(max_partial)
        self.counters = Counters()
        self.gaps: collections.deque[Gap] = collections.deque(maxlen=1000)
        self._partial: collections.OrderedDict[int, _Partial] = collections.OrderedDict()
        self._pending: dict[int, StreamSample] = {}
        self._next: int | None = None  # the next sample counter to release
        self._released: collections.deque[int] = collections.deque(maxlen=256)

    # -- datagrams in ---------------------------------------------------------------------------------
    def feed(self, data: bytes, received_ns: int | None = None) -> list[StreamSample]:
        """Consume one datagram; return the samples it releases (possibly none), in order."""
        c = self.counters
        c.datagrams += 1
        try:
            dg = decode_datagram(data)
        except ForeignDatagram:
            c.foreign += 1
            return []
        except ProtocolError:
            c.malformed += 1
            return []
        if not isinstance(dg, Datagram):
            c.other_messages += 1
            return []
        h = dg.header
        if h.character_id != self.character_id:
            c.other_character += 1
            return []
        if self.message_type is None:
            self.message_type = h.message_type
        elif h.message_type != self.message_type:
            c.wrong_type += 1
            return []
        key = h.sample_counter
        if self._next is not None and key < self._next:
            self._count_old(key)
            return []
        part = self._partial.get(key)
        if part is None:
            part = self._partial[key] = _Partial()
            while len(self._partial) > self.max_partial:
                self._partial.popitem(last=False)
                c.incomplete += 1
        if h.datagram_index in part.parts:
            c.duplicates += 1
            return []
        if h.last:
            if part.last_index is not None or any(i > h.datagram_index for i in part.parts):
                del self._partial[key]
                c.malformed += 1
                return []
            part.last_index = h.datagram_index
        part.parts[h.datagram_index] = dg
        part.received_ns = time.perf_counter_ns() if received_ns is None else received_ns
        if part.last_index is None or len(part.parts) != part.last_index + 1:
            return []
        del self._partial[key]
        sample = self._complete(key, part)
        if sample is None:
            return []
        return self._order(sample)

    def _count_old(self, key: int) -> None:
        if key in self._released:
            self.counters.duplicates += 1
        else:
            self.counters.late += 1

    def _complete(self, key: int, part: _Partial) -> StreamSample | None:
        parts = [part.parts[i] for i in range(part.last_index + 1)]
        if key in self._pending:
            self.counters.duplicates += 1
            return None
        ids = np.concatenate([p.ids for p in parts])
        owner = ids if self.message_type != 3 else np.array([point_segment(i) for i in ids])
        hit = np.flatnonzero(owner == self.segment)
        if not hit.size:
            self.counters.no_segment += 1
            return None
        raw = np.concatenate([p.positions for p in parts])[hit[0]]
        if not np.all(np.isfinite(raw)):
            self.counters.malformed += 1
            return None
        position = self.transform.apply(to_project(raw, self.message_type, self.units))[0]
        time_code = parts[-1].header.time_code_ms
        return StreamSample(key, time_code, time_code / 1000.0, position, part.received_ns)

    # -- ordering -------------------------------------------------------------------------------------
    def _order(self, sample: StreamSample) -> list[StreamSample]:
        self._pending[sample.sample_counter] = sample
        if self._next is None:  # the stream's start: wait for the window, an earlier sample may still come
            if max(self._pending) - min(self._pending) < self.reorder_window:
                return []
            self._next = min(self._pending)
        out: list[StreamSample] = []
        while self._pending:
            if self._next in self._pending:
                out.append(self._release(self._pending.pop(self._next)))
                continue
            newest = max(self._pending)
            if newest - self._next < self.reorder_window:
                break
            first = min(self._pending)
            self._gap(self._next, first - 1)
            self._next = first
        return out

    def _release(self, sample: StreamSample) -> StreamSample:
        self._released.append(sample.sample_counter)
        self._next = sample.sample_counter + 1
        self.counters.samples += 1
        # incomplete samples that can no longer be released
        for key in [k for k in self._partial if k < self._next]:
            del self._partial[key]
            self.counters.incomplete += 1
        return sample

    def _gap(self, first: int, last: int) -> None:
        gap = Gap(first, last)
        self.gaps.append(gap)
        self.counters.gaps += 1
        self.counters.missing_samples += gap.missing

    def flush(self) -> list[StreamSample]:
        """Release every held sample in order (end of stream), reporting the gaps between them."""
        out = []
        if self._next is None and self._pending:
            self._next = min(self._pending)
        for key in sorted(self._pending):
            if self._next is not None and key > self._next:
                self._gap(self._next, key - 1)
            out.append(self._release(self._pending.pop(key)))
        return out


class SampleQueue:
    """A bounded FIFO of samples: when full, :meth:`put` drops the oldest and counts it."""

    def __init__(self, maxsize: int = 1024, counters: Counters | None = None):
        if maxsize < 1:
            raise ValueError(f"--queue: expected a size >= 1, got {maxsize}")
        self.maxsize = int(maxsize)
        self.counters = counters if counters is not None else Counters()
        self._items: collections.deque = collections.deque()
        self._cond = threading.Condition()
        self.closed = False

    def __len__(self) -> int:
        return len(self._items)

    def put(self, item) -> None:
        with self._cond:
            if len(self._items) >= self.maxsize:
                self._items.popleft()
                self.counters.queue_dropped += 1
            self._items.append(item)
            self._cond.notify()

    def close(self) -> None:
        """No more items will come; :meth:`get` returns None once the queue is empty."""
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def get(self, timeout: float | None = None):
        """The oldest item; None after ``timeout`` seconds without one, or when closed and empty."""
        with self._cond:
            if not self._items and not self.closed:
                self._cond.wait(timeout)
            return self._items.popleft() if self._items else None


class UdpReceiver:
    """Reads MVN datagrams from a UDP socket on a thread into a :class:`StreamAssembler` and a queue.

    Use as a context manager (or call :meth:`start` / :meth:`stop`); read samples with :meth:`get`.
    ``port=0`` picks a free port (see :attr:`port`). Listens on ``host`` (default 127.0.0.1).
    """

    def __init__(self, assembler: StreamAssembler, *, host: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 queue_size: int = 1024):
        if not 0 <= int(port) <= 65535:
            raise ValueError(f"--port: expected 0..65535, got {port}")
        self.assembler = assembler
        self.queue = SampleQueue(queue_size, assembler.counters)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self._sock.bind((host, int(port)))
        except OSError as exc:
            self._sock.close()
            raise ValueError(f"--host/--port: cannot listen on {host}:{port} ({exc.strerror})") from None
        self._sock.settimeout(0.05)
        self.host, self.port = self._sock.getsockname()[:2]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="mvn-receiver", daemon=True)
        self.last_datagram = time.monotonic()
        #: the newest sample queued (None before the first)
        self.newest: StreamSample | None = None

    @property
    def counters(self) -> Counters:
        return self.assembler.counters

    def start(self) -> "UdpReceiver":
        self._thread.start()
        return self

    def _run(self) -> None:
        buffer = bytearray(65536)
        view = memoryview(buffer)
        while not self._stop.is_set():
            try:
                n = self._sock.recv_into(buffer)
            except socket.timeout:
                continue
            except OSError:
                break
            now = time.perf_counter_ns()
            self.last_datagram = time.monotonic()
            for sample in self.assembler.feed(bytes(view[:n]), now):
                self.queue.put(sample)
                self.newest = sample

    def get(self, timeout: float | None = None) -> StreamSample | None:
        """The next sample, or None after ``timeout`` seconds without one."""
        return self.queue.get(timeout)

    def stop(self) -> None:
        """Stop the thread, close the socket, and queue the samples still held for reordering."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self._sock.close()
        for sample in self.assembler.flush():
            self.queue.put(sample)
        self.queue.close()

    def __enter__(self) -> "UdpReceiver":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
