"""Xsens MVNX (XML, versions 3 and 4): read the right hand's position per frame; write a trajectory.

Layout read (namespace ``http://www.xsens.com/mvn/mvnx``, or none)::

    <mvnx version="4">
      <subject frameRate="60" ...>
        <segments><segment label="Pelvis" id="1"/> ... <segment label="RightHand" id="11"/> ...</segments>
        <frames>
          <frame time="0" type="identity"> ...    (calibration poses: skipped)
          <frame time="0" type="tpose"> ...
          <frame time="0" index="0" type="normal"><position>x y z x y z ...</position> ...</frame>

``position`` lists 3 floats (m) per segment in the order of ``segments``; ``time`` is milliseconds since
the start of the recording. The file is streamed with ``iterparse`` and every frame is cleared once read,
so memory stays flat for long recordings. The positions are resampled to the dataset's ``dt`` on the
frames' own time base (linear interpolation). Positions are Xsens' global frame, in metres: data recorded
elsewhere than this workcell need their own alignment to the workcell frame.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from pace_twin.data.recording import IMPORT_LIMITS, ImportLimits, recorded_trajectory
from pace_twin.data.trajectory import Trajectory
from pace_twin.exceptions import DataError
from pace_twin.files import atomic_write_text

__all__ = ["NAMESPACE", "SEGMENT", "read_mvnx", "write_mvnx", "mvnx_text"]

NAMESPACE = "http://www.xsens.com/mvn/mvnx"
#: The tracked segment.
SEGMENT = "RightHand"
_VERSIONS = ("3", "4")
#: A version attribute: major 3 or 4, optionally followed by numeric minor parts ("4", "4.1").
_VERSION = re.compile(r"[34](\.[0-9]+)*")


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def read_mvnx(path: str | os.PathLike, action: str, subject: int = 0, trial: int = 0, *, dt: float = 0.1,
              segment: str = SEGMENT, limits: ImportLimits | None = IMPORT_LIMITS,
              check_units: bool = True) -> Trajectory:
    """Read the ``segment`` (default ``RightHand``) position of every ``normal`` frame, resampled to ``dt``.

    Errors (ValueError) name the file and the frame (its ``index`` attribute, or its position among the
    normal frames) or the XML line: malformed XML, not an MVNX root, an unsupported version, no such
    segment, a frame without time, a position list of the wrong length, NaN/inf, duplicate or
    non-monotonic times, a recording too short for ``dt``, or one beyond ``limits`` (duration, gaps,
    a hand too far or too fast for metres unless ``check_units`` is False; see
    :class:`~pace_twin.data.io.ImportLimits`).
    """
    path = Path(path)
    where = str(path)
    labels: list[str] = []
    column = None
    frame_rate = None
    version = None
    times: list[float] = []
    rows: list[list[float]] = []
    frames_elem = None
    try:
        for event, elem in ET.iterparse(path, events=("start", "end")):
            tag = _local(elem.tag)
            if event == "start":
                if version is None:
                    if tag != "mvnx":
                        raise DataError(f"{where}: not an MVNX file: root element is <{tag}>, expected <mvnx>")
                    version = str(elem.get("version", "")).strip()
                    if not _VERSION.fullmatch(version):
                        raise DataError(f"{where}: unsupported MVNX version {version!r}; this reader knows 3 and 4 "
                                        "(e.g. '4' or '4.1')")
                elif tag == "subject" and elem.get("frameRate") is not None:
                    try:
                        frame_rate = float(elem.get("frameRate"))
                    except ValueError:
                        raise DataError(f"{where}: subject: field 'frameRate' is not a number: "
                                        f"{elem.get('frameRate')!r}") from None
                    if not (math.isfinite(frame_rate) and frame_rate > 0):
                        raise DataError(f"{where}: subject: field 'frameRate' must be a rate > 0 Hz, got "
                                        f"{elem.get('frameRate')!r}")
                elif tag == "frames":
                    frames_elem = elem
                    if segment not in labels:
                        raise DataError(f"{where}: no segment labelled {segment!r} among "
                                        f"{len(labels)} segments ({', '.join(labels[:5])}{'...' if len(labels) > 5 else ''})")
                    column = labels.index(segment)
                continue
            if tag == "segment" and frames_elem is None:
                labels.append(str(elem.get("label")))
            elif tag == "frame":
                if elem.get("type", "normal") == "normal":
                    times_row = _frame(elem, where, len(times), len(labels), column, frame_rate)
                    if times and times_row[0] <= times[-1]:
                        name = elem.get("index", str(len(times)))
                        kind = "duplicate" if times_row[0] == times[-1] else "non-monotonic"
                        raise DataError(f"{where}: frame {name}: {kind} time {elem.get('time')!r} ms "
                                        f"after {times[-1] * 1000:g} ms; times must increase strictly")
                    times.append(times_row[0])
                    rows.append(times_row[1])
                elem.clear()
                if frames_elem is not None:
                    frames_elem.clear()
    except ET.ParseError as exc:
        line, col = exc.position
        raise DataError(f"{where}: malformed XML at line {line}, column {col}: {exc}") from None
    if version is None:
        raise DataError(f"{where}: empty MVNX file")
    if column is None:
        raise DataError(f"{where}: no <frames> element (and so no segment {segment!r} positions)")
    meta = {"mvnx_version": version, "frame_rate_hz": frame_rate, "frames": len(times)}
    return recorded_trajectory(path, action, subject, trial, dt, np.array(times), np.array(rows).reshape(-1, 3), None,
                   source=where, meta=meta, what="normal frame", limits=limits, check_units=check_units,
                   name=lambda i: f"normal frame {i}")


def _frame(elem, where: str, count: int, n_segments: int, column: int, frame_rate: float | None):
    name = elem.get("index", str(count))
    time_text = elem.get("time")
    if time_text is None:
        if not frame_rate:
            raise DataError(f"{where}: frame {name}: missing field 'time' (ms), and the subject has no field "
                            "'frameRate' (Hz) to derive it from")
        t = count / frame_rate
    else:
        try:
            t = float(time_text) / 1000.0
        except ValueError:
            raise DataError(f"{where}: frame {name}: field 'time' is not a number: {time_text!r}") from None
        if not math.isfinite(t):
            raise DataError(f"{where}: frame {name}: field 'time' is {time_text!r} (NaN/inf)")
    position = None
    for child in elem:
        if _local(child.tag) == "position":
            position = child.text or ""
            break
    if position is None:
        raise DataError(f"{where}: frame {name}: missing field 'position'")
    try:
        values = [float(v) for v in position.split()]
    except ValueError:
        raise DataError(f"{where}: frame {name}: field 'position' holds a non-number") from None
    if len(values) != 3 * n_segments:
        raise DataError(f"{where}: frame {name}: field 'position' has {len(values)} values, "
                        f"expected 3 per segment x {n_segments} segments = {3 * n_segments}")
    xyz = values[3 * column: 3 * column + 3]
    if not all(math.isfinite(v) for v in xyz):
        raise DataError(f"{where}: frame {name}: field 'position' of {SEGMENT}: {xyz} (NaN/inf)")
    return t, xyz


def mvnx_text(traj: Trajectory, *, version: int = 4, label: str = "pace-twin") -> str:
    """MVNX text holding ``traj`` as the ``RightHand`` segment (the only one), one normal frame per sample
    at ``time = i * dt`` ms, after an identity and a T-pose calibration frame."""
    if str(version) not in _VERSIONS:
        raise DataError(f"write_mvnx: version must be 3 or 4, got {version!r}")
    rate = 1.0 / traj.dt
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<mvnx xmlns="{NAMESPACE}" version="{version}">',
        f'<comment>{traj.action}, subject {traj.subject}, trial {traj.trial}: written by pace-twin</comment>',
        f'<subject label={quoteattr(label)} frameRate="{rate:.12g}" segmentCount="1">',
        "<segments>",
        f'<segment label="{SEGMENT}" id="1"/>',
        "</segments>",
        '<frames segmentCount="1">',
    ]
    first = " ".join(repr(float(v)) for v in traj.positions[0])
    for kind in ("identity", "tpose"):
        lines.append(f'<frame time="0" type="{kind}"><position>{first}</position></frame>')
    for i, p in enumerate(traj.positions):
        ms = round(i * traj.dt * 1000.0, 6)
        ms_text = str(int(ms)) if ms == int(ms) else repr(ms)
        lines.append(f'<frame time="{ms_text}" index="{i}" type="normal"><position>'
                     f"{float(p[0])!r} {float(p[1])!r} {float(p[2])!r}</position></frame>")
    lines += ["</frames>", "</subject>", "</mvnx>", ""]
    return "\n".join(lines)


def write_mvnx(path: str | os.PathLike, traj: Trajectory, *, version: int = 4) -> None:
    """Write ``traj`` as an MVNX file (atomic). ``read_mvnx`` at the same ``dt`` gives the positions back."""
    atomic_write_text(path, mvnx_text(traj, version=version))
