"""pace_twin.live: the estimators, the PACE policies and the twin on a real-time Xsens MVN stream.

One concept per module, in the order the data flow through them:

- :mod:`~pace_twin.live.protocol`: MVN network-stream datagrams (24-byte header, pose types 01/02/03),
  encode and decode; :mod:`~pace_twin.live.frames`: units and axes to the project's frame.
- :mod:`~pace_twin.live.receiver`: :class:`StreamAssembler` (reassembly, order, counters),
  :class:`SampleQueue` (bounded, drops the oldest), :class:`UdpReceiver` (the socket thread).
- :mod:`~pace_twin.live.sender`: recordings replayed as a stream, with loss, reordering, duplication,
  jitter; :mod:`~pace_twin.live.sources`: network or in-process replay, the same decoder.
- :mod:`~pace_twin.live.resampling`: :class:`TimeCodeResampler`, the stream on the estimator's grid.
- :mod:`~pace_twin.live.pipeline`: :class:`EstimatePipeline` (``live estimate``), :class:`HumanProgress`
  (the task's sequence, the end-of-action rule).
- :mod:`~pace_twin.live.assist`: :class:`AssistLoop` (``live assist``); :mod:`~pace_twin.live.messages`:
  its JSON-lines schema (versioned); :mod:`~pace_twin.live.publish`: stdout, file or UDP.
- :mod:`~pace_twin.live.twin`: :class:`LiveTwinRunner` (``live twin``).

Documentation: docs/live.md. Names are imported on first use (``--help`` stays instant).
"""

from __future__ import annotations

from pace_twin.lazy import lazy_exports

_EXPORTS = {
    "ProtocolError": "protocol", "ForeignDatagram": "protocol", "encode_sample": "protocol",
    "decode_datagram": "protocol", "DEFAULT_PORT": "protocol", "SPEC": "protocol",
    "WorkcellTransform": "frames",
    "StreamSample": "receiver", "StreamAssembler": "receiver", "SampleQueue": "receiver", "UdpReceiver": "receiver",
    "Counters": "receiver",
    "Impairments": "sender", "load_recording": "sender", "stream_datagrams": "sender", "send": "sender",
    "network_samples": "sources", "replay_samples": "sources",
    "TimeCodeResampler": "resampling",
    "EstimatePipeline": "pipeline", "HumanProgress": "pipeline",
    "AssistLoop": "assist",
    "SCHEMA": "messages", "SCHEMA_VERSION": "messages", "validate": "messages",
    "Publisher": "publish",
    "LiveTwinRunner": "twin",
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_exports(__name__, _EXPORTS, globals())
