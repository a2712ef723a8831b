"""The Xsens MVN real-time network streaming protocol: encode and decode pose datagrams.

Followed: Xsens, *MVN real-time network streaming Protocol Specification*, document MV0305P, revision N
(September 2018), sections 2.4-2.5 (cross-checked against revision J, March 2015, which has the same
header and pose layouts). Everything is big-endian ("network order"); one sample (one pose of one
character) travels as one or more UDP datagrams, each with this 24-byte header:

======  =====================  ====================================================================
offset  field                  meaning
======  =====================  ====================================================================
0-5     ID string              ASCII ``MXTP`` + two-digit message type, e.g. ``MXTP02``
6-9     sample counter         uint32, +1 per sample sent (the sender may skip frames)
10      datagram counter       low 7 bits: index of this datagram in its sample; MSB: last datagram
11      number of items        uint8, segments / points in *this* datagram
12-15   time code              uint32, ms since the start of the recording
16      character ID           uint8, 0 in single-character set-ups
17      body segments          uint8 (23; filled from MVN 2019 on, 0 from older senders)
18      props                  uint8 (0-4)
19      finger segments        uint8 (0 or 40)
20-21   reserved               zero
22-23   payload size           uint16, bytes after the header in this datagram
======  =====================  ====================================================================

Pose messages handled (bytes per item; item order: body segments, props, left then right fingers):

- ``01`` pose, Euler: segment ID int32, position x y z float32, Euler x y z float32 (degrees): 28 B
- ``02`` pose, quaternion: segment ID int32, position x y z float32, q1..q4 = w x y z float32: 32 B
- ``03`` point positions: point ID int32, position x y z float32: 16 B

Segment IDs are 1-based (:data:`SEGMENTS`). Other message types (meta data, scale, joint angles,
kinematics, time code) are recognised as MVN traffic and left to other consumers. The units and axes of
the positions differ by message type; :mod:`pace_twin.live.frames` converts them, in one place.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from pace_twin.exceptions import DataError

__all__ = [
    "SPEC",
    "DEFAULT_PORT",
    "MAGIC",
    "HEADER",
    "HEADER_SIZE",
    "POSE_TYPES",
    "ITEM_SIZE",
    "SEGMENTS",
    "segment_id",
    "MAX_DATAGRAM",
    "Header",
    "Datagram",
    "ProtocolError",
    "ForeignDatagram",
    "encode_sample",
    "decode_header",
    "decode_datagram",
    "point_segment",
]

#: The specification this module follows.
SPEC = "Xsens MV0305P rev. N (Sept 2018), MVN real-time network streaming protocol"
#: The spec's default port (X = 9, M = 6, E = 3 of the XME API).
DEFAULT_PORT = 9763
MAGIC = b"MXTP"
HEADER = struct.Struct(">6sIBBIBBBBxxH")
HEADER_SIZE = HEADER.size
assert HEADER_SIZE == 24
#: Pose message types and their item layouts (after the int32 ID): float32 fields per item.
POSE_TYPES = {1: 6, 2: 7, 3: 3}
#: Bytes per item of each pose message type.
ITEM_SIZE = {t: 4 + 4 * n for t, n in POSE_TYPES.items()}
#: Other MVN message types (recognised, not decoded): meta data, scale, joint angles, kinematics, CoM, time code.
OTHER_TYPES = frozenset({5, 12, 13, 20, 21, 22, 23, 24, 25})
#: A datagram stays below a 1500-byte Ethernet MTU minus IP (20) and UDP (8) headers.
MAX_DATAGRAM = 1472

#: The 23 body segments, ID = position + 1 (spec table "segment IDs"); names as in MVNX files.
SEGMENTS = ("Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head", "RightShoulder", "RightUpperArm",
            "RightForeArm", "RightHand", "LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand",
            "RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToe", "LeftUpperLeg", "LeftLowerLeg",
            "LeftFoot", "LeftToe")
_ALIASES = {"right": "RightHand", "left": "LeftHand"}


def segment_id(name: str) -> int:
    """The 1-based segment ID of ``name`` (an MVNX label such as ``RightHand``, case-insensitive, or
    ``right`` / ``left`` for the hands); ValueError naming ``--segment`` otherwise."""
    label = _ALIASES.get(str(name).lower(), name)
    for i, s in enumerate(SEGMENTS):
        if s.lower() == str(label).lower():
            return i + 1
    raise ValueError(f"--segment: unknown segment {name!r}; expected one of right, left, {', '.join(SEGMENTS)}")


def point_segment(point_id: int) -> int:
    """The segment a type-03 point belongs to: the spec's 256 x segment ID + local ID (sec. 2.5.10)."""
    return int(point_id) >> 8


class ProtocolError(DataError):
    """A datagram that claims to be MVN but is not well formed (truncated, wrong sizes, bad counts)."""


class ForeignDatagram(DataError):
    """A datagram that is not MVN traffic at all (no ``MXTP`` magic)."""


class Header(NamedTuple):
    """The 24-byte header of one datagram (see the module's table)."""

    message_type: int
    sample_counter: int
    datagram_index: int
    last: bool
    items: int
    time_code_ms: int
    character_id: int
    body_segments: int
    props: int
    finger_segments: int
    payload_size: int


class Datagram(NamedTuple):
    """One decoded pose datagram: its header, item IDs (k,) int32, positions (k, 3) float32 in the
    stream's own units and axes, and orientations (k, 3) Euler degrees, (k, 4) quaternions or None."""

    header: Header
    ids: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray | None


def _dtype(message_type: int) -> np.dtype:
    return np.dtype([("id", ">i4"), ("values", ">f4", (POSE_TYPES[message_type],))])


def encode_sample(message_type: int, sample_counter: int, time_code_ms: int, ids, positions,
                  orientations=None, *, character_id: int = 0, body_segments: int = 23, props: int = 0,
                  finger_segments: int = 0, max_datagram: int = MAX_DATAGRAM) -> list[bytes]:
    """The datagrams of one sample: ``ids`` (k,), ``positions`` (k, 3) and, for types 01 / 02,
    ``orientations`` (k, 3) degrees / (k, 4) w x y z (default: zero angles / identity quaternion).

    Items are split over as many datagrams as ``max_datagram`` bytes each allow.
    """
    if message_type not in POSE_TYPES:
        raise ValueError(f"message_type: expected one of {sorted(POSE_TYPES)}, got {message_type!r}")
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(ids) != len(positions) or not len(ids):
        raise ValueError(f"ids, positions: expected k >= 1 IDs and (k, 3) positions, got {len(ids)} and {positions.shape}")
    records = np.zeros(len(ids), dtype=_dtype(message_type))
    records["id"] = ids
    records["values"][:, :3] = positions
    if message_type in (1, 2):
        width = 3 if message_type == 1 else 4
        if orientations is None:
            orientations = np.zeros((len(ids), width))
            if message_type == 2:
                orientations[:, 0] = 1.0
        orientations = np.asarray(orientations, dtype=np.float64).reshape(len(ids), width)
        records["values"][:, 3:] = orientations
    per = max(1, (max_datagram - HEADER_SIZE) // ITEM_SIZE[message_type])
    chunks = [records[i:i + per] for i in range(0, len(records), per)]
    if len(chunks) > 0x7F:
        raise ValueError(f"sample of {len(ids)} items needs {len(chunks)} datagrams; the protocol allows 127")
    out = []
    magic = MAGIC + b"%02d" % message_type
    for i, chunk in enumerate(chunks):
        counter = i | (0x80 if i == len(chunks) - 1 else 0)
        payload = chunk.tobytes()
        out.append(HEADER.pack(magic, sample_counter & 0xFFFFFFFF, counter, len(chunk), time_code_ms & 0xFFFFFFFF,
                               character_id, body_segments, props, finger_segments, len(payload)) + payload)
    return out


def decode_header(data: bytes) -> Header:
    """The header of ``data``; ForeignDatagram without the magic, ProtocolError if malformed."""
    if len(data) < 4 or data[:4] != MAGIC:
        raise ForeignDatagram("not an MVN datagram (no 'MXTP' magic)")
    if len(data) < HEADER_SIZE:
        raise ProtocolError(f"truncated header: {len(data)} bytes, expected {HEADER_SIZE}")
    ident, sample, counter, items, time_code, character, segments, props, fingers, size = HEADER.unpack_from(data)
    digits = ident[4:6]
    if not digits.isdigit():
        raise ProtocolError(f"message type {digits!r}: expected two ASCII digits")
    if size != len(data) - HEADER_SIZE:
        raise ProtocolError(f"payload size field {size} != {len(data) - HEADER_SIZE} bytes received")
    return Header(int(digits), sample, counter & 0x7F, bool(counter & 0x80), items, time_code, character,
                  segments, props, fingers, size)


def decode_datagram(data: bytes) -> Datagram | Header:
    """Decode one datagram: a :class:`Datagram` for pose types 01/02/03, the bare :class:`Header` for
    other MVN message types. Raises ForeignDatagram or ProtocolError (never anything else) for bad input.
    """
    header = decode_header(data)
    if header.message_type not in POSE_TYPES:
        return header
    item = ITEM_SIZE[header.message_type]
    if header.items * item != header.payload_size:
        raise ProtocolError(f"MXTP{header.message_type:02d}: {header.items} items of {item} bytes do not fill "
                            f"the {header.payload_size}-byte payload")
    records = np.frombuffer(data, dtype=_dtype(header.message_type), offset=HEADER_SIZE, count=header.items)
    values = records["values"].astype(np.float32)
    orient = values[:, 3:] if header.message_type in (1, 2) else None
    return Datagram(header, records["id"].astype(np.int32), values[:, :3], orient)
