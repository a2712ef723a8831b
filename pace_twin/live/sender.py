"""Replaying a recording as an MVN stream: real time or faster, with optional network impairments.

A recording (MVNX, CSV, NPZ, or the built-in demonstration) is read at the stream's rate (``--rate``,
linear interpolation on its own time base, :func:`pace_twin.data.read_trajectory`) and sent as pose
datagrams (:mod:`pace_twin.live.protocol`) of the chosen segment: sample counter ``i`` from 0, time
code ``round(1000 * i / rate)`` ms, positions converted to the message type's units and axes
(:mod:`pace_twin.live.frames`), orientation the identity (the recordings hold positions only).

Built-in demonstrations (no file needed):

- ``demo``: the whole task as one human would do it: the first test demonstration of each human-only
  action in task order, the hand holding still after each for the mean duration of the joint action
  that follows (:class:`pace_twin.tasks.durations.DurationModel`), the last one included;
- ``demo:ACTION`` (or ``demo:ACTION:INDEX``): one test demonstration of that action.

Impairments (:class:`Impairments`) draw from a ``numpy.random.Generator`` seeded by ``seed``: loss and
duplication per datagram, reordering (a datagram is held back and sent after the next one), jitter (a
uniform extra delay per datagram, ``0 .. jitter_s``; the schedule stays in order).
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass, field
from typing import Iterator, NamedTuple, cast

import numpy as np

from pace_twin.live.frames import WorkcellTransform, from_project
from pace_twin.live.protocol import DEFAULT_PORT, POSE_TYPES, encode_sample, segment_id

__all__ = ["Recording", "load_recording", "Impairments", "SendReport", "stream_datagrams", "check_speed", "send"]


class Recording(NamedTuple):
    """Positions (m, 3) m in the workcell frame at ``rate`` Hz, and where they came from."""

    positions: np.ndarray
    rate: float
    source: str
    #: (start sample, action) for each human-only action of a ``demo`` (its timeline); else empty.
    actions: tuple = ()

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self.positions)) / self.rate


def _check_rate(rate) -> float:
    rate = float(rate)
    if not (np.isfinite(rate) and 0 < rate <= 1000):
        raise ValueError(f"--rate: expected a rate in (0, 1000] Hz, got {rate!r}")
    return rate


def _demo(spec: str, rate: float, dataset=None) -> Recording:
    from pace_twin.data import builtin_dataset
    from pace_twin.data.recording import resample
    from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, check_action
    from pace_twin.tasks.durations import DurationModel

    ds = dataset if dataset is not None else builtin_dataset()
    parts = spec.split(":")
    if len(parts) == 1:
        joint = DurationModel.load().joint
        pieces: list[np.ndarray] = []
        actions: list[tuple[int, str]] = []
        for human in HUMAN_ACTIONS:
            if human.is_joint:  # the last one too: the task ends when it does, so the stream must cover it
                l = [a for a in HUMAN_ACTIONS if a.is_joint].index(human)
                pieces.append(np.repeat(pieces[-1][-1:], int(round(joint[l][0] / cast(float, ds.dt))), axis=0))
                continue
            actions.append((sum(len(p) for p in pieces), human.name))
            pieces.append(ds.split(human.name, "test")[0].positions)
        positions, dt = np.concatenate(pieces), cast(float, ds.dt)  # the built-in data have one period
    else:
        action = check_action(parts[1], where=f"{spec}: action")
        try:
            index = int(parts[2]) if len(parts) > 2 else 0
            traj = ds.split(action, "test")[index]
        except (ValueError, IndexError):
            raise ValueError(f"{spec}: expected demo:ACTION[:INDEX] with INDEX a test demonstration "
                             f"(0..{len(ds.split(action, 'test')) - 1})") from None
        positions, dt, actions = traj.positions, traj.dt, [(0, action)]
    times = np.arange(len(positions)) * dt
    out = resample(times, positions, 1.0 / rate, where=spec)
    scale = (1.0 / dt) / rate  # demonstration samples per stream sample
    return Recording(out, rate, spec, tuple((int(round(s / scale)), a) for s, a in actions))


def load_recording(source: str, rate: float = 60.0, *, action: str = "rail_placing", units: str | None = None,
                   dataset=None) -> Recording:
    """Read ``source`` (a file path, ``demo`` or ``demo:ACTION[:INDEX]``) at ``rate`` Hz.

    Files are read with :func:`pace_twin.data.read_trajectory` (``units`` for CSV/NPZ positions;
    ``action`` only labels the trajectory).
    """
    rate = _check_rate(rate)
    if str(source) == "demo" or str(source).startswith("demo:"):
        return _demo(str(source), rate, dataset)
    from pace_twin.data import read_trajectory

    traj = read_trajectory(source, action, dt=1.0 / rate, units=units)
    return Recording(traj.positions, rate, str(source))


@dataclass(frozen=True)
class Impairments:
    """Network faults to inject: probabilities per datagram and a jitter bound (s)."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    jitter_s: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in ("loss", "duplicate", "reorder"):
            p = getattr(self, name)
            if not (isinstance(p, (int, float)) and 0.0 <= p < 1.0):
                raise ValueError(f"--{name}: expected a probability in [0, 1), got {p!r}")
        if not (np.isfinite(self.jitter_s) and self.jitter_s >= 0):
            raise ValueError(f"--jitter: expected a delay >= 0 s, got {self.jitter_s!r}")


@dataclass
class SendReport:
    """What a replay sent: counts, and the sample counters of datagrams dropped on purpose."""

    samples: int = 0
    datagrams: int = 0
    dropped: list[int] = field(default_factory=list)
    duplicated: int = 0
    reordered: int = 0
    wall_s: float = 0.0

    def to_dict(self) -> dict:
        return {"samples": self.samples, "datagrams": self.datagrams, "dropped": len(self.dropped),
                "duplicated": self.duplicated, "reordered": self.reordered, "wall_s": round(self.wall_s, 3)}


def stream_datagrams(recording: Recording, *, message_type: int = 2, segment: str = "RightHand",
                     units: str | None = None, transform: WorkcellTransform | None = None,
                     impairments: Impairments | None = None, report: SendReport | None = None,
                     max_datagram: int | None = None) -> Iterator[tuple[float, bytes]]:
    """``(stream time s, datagram)`` pairs of the whole recording, impairments applied, in send order."""
    if message_type not in POSE_TYPES:
        raise ValueError(f"--message-type: expected one of {sorted(POSE_TYPES)}, got {message_type!r}")
    item = segment_id(segment)
    if message_type == 3:
        item = item << 8 | 1  # point 1 of the segment (spec 2.5.10: 256 x segment ID + local ID)
    transform = transform or WorkcellTransform()
    imp = impairments or Impairments()
    rng = np.random.default_rng(imp.seed)
    report = report if report is not None else SendReport()
    stream = from_project(transform.invert(recording.positions), message_type, units)
    kwargs = {} if max_datagram is None else {"max_datagram": max_datagram}
    held: tuple[float, bytes] | None = None
    for i, position in enumerate(stream):
        t = i / recording.rate
        report.samples += 1
        for data in encode_sample(message_type, i, int(round(1000.0 * t)), [item], position[None], **kwargs):
            u = rng.random(4)  # one draw per fault and datagram, whatever the probabilities
            if u[0] < imp.loss:
                report.dropped.append(i)
                continue
            send_t = t + u[3] * imp.jitter_s
            copies = 2 if u[1] < imp.duplicate else 1
            report.duplicated += copies - 1
            for _ in range(copies):
                if held is None and u[2] < imp.reorder:
                    held = (send_t, data)
                    report.reordered += 1
                    continue
                report.datagrams += 1
                yield send_t, data
                if held is not None:
                    report.datagrams += 1
                    yield max(send_t, held[0]), held[1]
                    held = None
    if held is not None:
        report.datagrams += 1
        yield held


def check_speed(speed) -> float:
    """``speed`` as a finite factor > 0, or a ValueError naming ``--speed``."""
    value = float(speed)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"--speed: expected a factor > 0 (1 = real time), got {speed!r}")
    return value


def send(recording: Recording, *, host: str = "127.0.0.1", port: int = DEFAULT_PORT, speed: float = 1.0,
         **options) -> SendReport:
    """Send ``recording`` over UDP to ``host:port``, sample ``i`` at ``i / (rate * speed)`` s after the
    start (``speed`` > 1 replays faster); ``options`` go to :func:`stream_datagrams`. Blocks until done."""
    speed = check_speed(speed)
    if not 0 < int(port) <= 65535:
        raise ValueError(f"--port: expected 1..65535, got {port}")
    report = SendReport()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.perf_counter()
    try:
        for t, data in stream_datagrams(recording, report=report, **options):
            wait = start + t / speed - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            sock.sendto(data, (host, int(port)))
    finally:
        sock.close()
    report.wall_s = time.perf_counter() - start
    return report
