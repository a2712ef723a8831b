"""Where stream samples come from: the network (:class:`UdpReceiver`) or a file replayed in-process.

Both go through the same :class:`~pace_twin.live.receiver.StreamAssembler`: the replay encodes the
recording with the sender's encoder (:func:`pace_twin.live.sender.stream_datagrams`) and feeds the
datagrams to the assembler without a socket, so ``--replay FILE`` gives what a lossless network gives:
the reference the network path must match.
"""

from __future__ import annotations

import time
from typing import Iterator

from pace_twin.live.receiver import StreamAssembler, StreamSample, UdpReceiver
from pace_twin.live.sender import load_recording, stream_datagrams

__all__ = ["network_samples", "replay_samples"]


def network_samples(receiver: UdpReceiver, timeout_s: float) -> Iterator[StreamSample]:
    """Samples from a started receiver until ``timeout_s`` seconds pass without data (then the samples
    still held for reordering). The caller stops the receiver (closing the generator does)."""
    if not timeout_s > 0:
        raise ValueError(f"--timeout: expected seconds > 0, got {timeout_s!r}")
    try:
        last = time.monotonic()
        while True:
            sample = receiver.get(timeout=min(0.05, timeout_s))
            if sample is not None:
                last = time.monotonic()
                yield sample
                continue
            if time.monotonic() - max(last, receiver.last_datagram) >= timeout_s:
                break
        receiver.stop()
        while (sample := receiver.get(timeout=0)) is not None:
            yield sample
    finally:
        receiver.stop()


def replay_samples(source: str, assembler: StreamAssembler, *, rate: float = 60.0, message_type: int = 2,
                   units: str | None = None, dataset=None, action: str = "rail_placing") -> Iterator[StreamSample]:
    """The samples of ``source`` (file or ``demo[:ACTION]``) sent at ``rate`` Hz as ``message_type``
    datagrams, decoded by ``assembler`` (so with its segment, units and transform)."""
    recording = load_recording(source, rate, action=action, dataset=dataset)
    for _, data in stream_datagrams(recording, message_type=message_type, units=units,
                                    segment=_segment_name(assembler), transform=assembler.transform):
        yield from assembler.feed(data)
    yield from assembler.flush()


def _segment_name(assembler: StreamAssembler) -> str:
    from pace_twin.live.protocol import SEGMENTS

    return SEGMENTS[assembler.segment - 1]
