"""Perturbations of demonstrations along named axes, each at a level from none to severe: what the
robustness suite (``pace-twin bench robustness``) applies to the test split.

=============  =================================================================  ==========================
axis           what changes                                                       levels (first: none)
=============  =================================================================  ==========================
offset         a constant offset of the hand position (random direction), m       0, 0.025, 0.05, 0.1, 0.2
gain           the motion scaled about its first sample (body size)               1, 1.1, 1.2, 1.35, 1.5
drift          added slow sensor drift, SD per axis, m                            0, 0.02, 0.05, 0.1, 0.2
noise          added white sensor noise, SD per axis, m                           0, 0.005, 0.01, 0.02, 0.04
dropped        expected share of frames lost (each repeats the last received)     0, 0.1, 0.2, 0.3, 0.5
pauses         inserted still pauses (3), total as a share of the duration        0, 0.1, 0.25, 0.5, 1
tempo          the rest of the action, from a random point, slowed by this factor 1, 1.25, 1.5, 2, 3
handedness     share of subjects working with the other hand (regenerated)        0, 0.25, 0.5, 0.75, 1
stance         the subject stands this far along the table, either way (regen.)   0, 0.1, 0.2, 0.3, 0.4
=============  =================================================================  ==========================

The sensor axes use :class:`pace_twin.data.sensor.SensorModel` (one implementation). ``handedness`` and
``stance`` regenerate the trajectory with the subject changed (`SubjectStyle.mirrored` / `moved`): the
trial keeps its timing and its via points (a rail still goes into its slot), while the body-dependent
motion moves; they need synthetic data (the generator's seed and knobs).

Every perturbation keeps an exact phase exact: it is carried along (pauses hold it, a tempo change
resamples it with the motion), so it stays non-decreasing from 0 to 1. A perturbation's random draws
(direction, pause places, change point, noise) depend on the axis, the trajectory and ``seed``, never on
the level: levels of one axis differ only in size, and the level that means none returns the trajectory
itself.

A trajectory's clean positions (the motion before the sensor's errors) follow the motion axes (offset,
gain, pauses, tempo, and the regenerating ones) and stay as they were under the sensor axes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pace_twin.data.sensor import SensorModel
from pace_twin.data.trajectory import Trajectory
from pace_twin.tasks.chair_assembly import HUMAN_ONLY_ACTIONS

__all__ = ["Axis", "AXES", "perturb"]


@dataclass(frozen=True)
class Axis:
    """One perturbation axis: its ``levels`` (the first means none; severity grows along them)."""

    name: str
    description: str
    unit: str
    levels: tuple[float, ...]
    regenerates: bool = False

    @property
    def none(self) -> float:
        return self.levels[0]


AXES: dict[str, Axis] = {a.name: a for a in (
    Axis("offset", "constant offset of the hand position", "m", (0.0, 0.025, 0.05, 0.1, 0.2)),
    Axis("gain", "motion scaled about its first sample (body size)", "x", (1.0, 1.1, 1.2, 1.35, 1.5)),
    Axis("drift", "added slow sensor drift (SD per axis)", "m", (0.0, 0.02, 0.05, 0.1, 0.2)),
    Axis("noise", "added white sensor noise (SD per axis)", "m", (0.0, 0.005, 0.01, 0.02, 0.04)),
    Axis("dropped", "share of frames dropped (each repeats the last received)", "share", (0.0, 0.1, 0.2, 0.3, 0.5)),
    Axis("pauses", "inserted still pauses, total as a share of the duration", "share", (0.0, 0.1, 0.25, 0.5, 1.0)),
    Axis("tempo", "rest of the action slowed from a random point", "x", (1.0, 1.25, 1.5, 2.0, 3.0)),
    Axis("handedness", "share of subjects working with the other hand", "share", (0.0, 0.25, 0.5, 0.75, 1.0),
         regenerates=True),
    Axis("stance", "subject standing this far along the table", "m", (0.0, 0.1, 0.2, 0.3, 0.4), regenerates=True),
)}

_PAUSES = 3
_GAP_FRAMES = 2.0  # mean length of a run of dropped frames


def _rng(axis: str, traj: Trajectory, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), list(AXES).index(axis), HUMAN_ONLY_ACTIONS.index(traj.action),
                                  traj.subject, traj.trial])


def perturb(traj: Trajectory, axis: str, level: float, *, seed: int = 0, generator=None) -> Trajectory:
    """``traj`` perturbed along ``axis`` at ``level``.

    Args:
        traj: a demonstration (with or without an exact phase).
        axis: a key of :data:`AXES`. level: a value of that axis (any value in its range works).
        seed: the perturbation's seed (its draws depend on it, the axis and the trajectory).
        generator: ``(seed, GeneratorConfig)`` of the synthetic data ``traj`` came from; needed by the axes
            that regenerate (``handedness``, ``stance``).

    Raises:
        ValueError: unknown axis, a level out of range, or a regenerating axis without ``generator``.
    """
    if axis not in AXES:
        raise ValueError(f"perturbation: unknown axis {axis!r}; expected one of {', '.join(AXES)}")
    spec = AXES[axis]
    level = float(level)
    lo, hi = min(spec.levels), max(spec.levels)
    if not (np.isfinite(level) and lo <= level <= hi):
        raise ValueError(f"perturbation {axis!r}: level must be in [{lo}, {hi}] {spec.unit}, got {level!r}")
    if level == spec.none:
        return traj
    rng = _rng(axis, traj, seed)
    if spec.regenerates:
        return _regenerated(traj, axis, level, rng, generator)
    p, dt = np.asarray(traj.positions), traj.dt
    if axis == "offset":
        direction = rng.normal(size=3)
        return _with(traj, lambda x: x + level * direction / np.linalg.norm(direction))
    if axis == "gain":
        return _with(traj, lambda x: x[0] + level * (x - x[0]))
    if axis in ("drift", "noise", "dropped"):
        sensor = SensorModel(noise_std=level if axis == "noise" else 0.0,
                             drift_std=level if axis == "drift" else 0.0,
                             dropout_probability=level / (_GAP_FRAMES * (1 - level)) if axis == "dropped" else 0.0,
                             dropout_mean_frames=_GAP_FRAMES)
        return replace(traj, positions=np.round(sensor.apply(p, dt, rng), 6))  # the motion stays as it was
    if axis == "pauses":
        return _paused(traj, level, rng)
    return _slowed(traj, level, rng)


def _with(traj: Trajectory, motion) -> Trajectory:
    """``traj`` with ``motion`` ((m, 3) -> (m, 3)) applied to its positions and to its clean positions: a
    change of the motion itself, unlike the sensor axes."""
    clean = traj.clean_positions
    return replace(traj, positions=np.round(motion(np.asarray(traj.positions)), 6),
                   clean_positions=None if clean is None else np.round(motion(np.asarray(clean)), 6))


def _paused(traj: Trajectory, share: float, rng: np.random.Generator) -> Trajectory:
    """Insert :data:`_PAUSES` still pauses (the hand holds where it is, the phase stands) at random
    samples, splitting ``share`` of the duration among them at random."""
    m = len(traj)
    at = np.sort(rng.integers(1, m - 1, _PAUSES))
    weights = rng.dirichlet(np.ones(_PAUSES))
    lengths = np.rint(weights * share * (m - 1)).astype(int)
    index = np.concatenate([np.arange(m), np.repeat(at, lengths)])
    index = np.sort(index, kind="stable")
    return replace(traj, positions=traj.positions[index], phase=None if traj.phase is None else traj.phase[index],
                   clean_positions=None if traj.clean_positions is None else traj.clean_positions[index])


def _slowed(traj: Trajectory, factor: float, rng: np.random.Generator) -> Trajectory:
    """From a random point 30-70 % of the way through, the motion (and its phase) runs ``factor`` times
    slower; resampled at the trajectory's rate by linear interpolation."""
    t = traj.times
    total = t[-1]
    change = rng.uniform(0.3, 0.7) * total
    new_total = change + factor * (total - change)
    tau = np.arange(int(round(new_total / traj.dt)) + 1) * traj.dt
    source = np.where(tau < change, tau, change + (tau - change) / factor)
    source[-1] = total
    def resampled(x):
        return np.round(np.column_stack([np.interp(source, t, x[:, k]) for k in range(3)]), 6)

    clean = None if traj.clean_positions is None else resampled(traj.clean_positions)
    phase = None
    if traj.phase is not None:
        phase = np.interp(source, t, traj.phase)
        phase[0], phase[-1] = 0.0, 1.0
    return replace(traj, positions=resampled(traj.positions), phase=None if phase is None else np.round(phase, 6),
                   clean_positions=clean)


def _regenerated(traj: Trajectory, axis: str, level: float, rng: np.random.Generator, generator) -> Trajectory:
    from pace_twin.data.synthetic import SubjectStyle, generate_trajectory

    if generator is None:
        raise ValueError(f"perturbation {axis!r}: needs synthetic data (the generator's seed and knobs); "
                         f"{traj.name} has none")
    seed, config = generator
    style = SubjectStyle.draw(seed, traj.subject, config)
    if axis == "handedness":
        # the subject's own draw decides whether they are among the share working with the other hand
        if np.random.default_rng([int(seed), list(AXES).index(axis), traj.subject]).random() >= level:
            return traj
        style = style.mirrored()
    else:
        style = style.moved(dx=float(rng.choice([-1.0, 1.0])) * level)
    blunder = bool(traj.meta.get("blunders", 0)) if traj.action == "rail_placing" else None
    return generate_trajectory(traj.action, traj.subject, traj.trial, seed, config, blunder=blunder, style=style)
