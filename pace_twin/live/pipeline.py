"""The live estimate pipeline: stream samples -> resampled to ``dt`` -> phase, confidence, completion time.

Per human-only action, the estimator (any registry name, :func:`pace_twin.estimators.make`) is prepared
on the action's reference and training demonstrations and the hybrid completion-time predictor is fitted
on its training phases (:func:`pace_twin.estimators.evaluation.prepare_predictor`), exactly as the
``completion`` benchmark does; the file path and the live path share them.

:class:`HumanProgress` follows the task's action sequence (``--actions auto``): the end-of-action rule
is that the human has finished its part when the estimated phase reaches ``end_phase`` (default 0.95).
The paper gives no automatic rule (its demonstrations were segmented by the human pressing the
assistance button, its user study's action ends annotated from video afterwards); this one
is the natural reading of "the phase is the fraction of the action done", and the threshold stays
below 1 because an open-end alignment rarely reaches the reference's last sample exactly. After a
human-only action the human is in the following joint action; who ends it depends on the caller:
:class:`EstimatePipeline` (no robot) lets it last its mean duration (:class:`~pace_twin.tasks.durations.DurationModel`),
the assist loop ends it when the robot has done it with the human.
"""

from __future__ import annotations

from typing import NamedTuple, cast

import numpy as np

from pace_twin.live.receiver import StreamSample
from pace_twin.live.resampling import GridSample, TimeCodeResampler
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, HUMAN_ONLY_ACTIONS, check_action, joint_index

__all__ = ["DEFAULT_END_PHASE", "ActionModel", "HumanProgress", "ProgressRecord", "EstimatePipeline",
           "parse_actions"]

#: Phase at which the human's part of an action counts as done (``--end-phase``).
DEFAULT_END_PHASE = 0.95


def parse_actions(text: str | None, action: str | None) -> list[str] | None:
    """``--actions auto`` -> None (the task's sequence); else the single ``--action``."""
    if text is not None:
        if text != "auto":
            raise ValueError(f"--actions: expected 'auto' (the task's action sequence), got {text!r}")
        return None
    if action is None:
        raise ValueError("--action: expected an action id (rail_placing, screw_placing, screwing) or --actions auto")
    return [check_action(action, where="--action")]


class ActionModel:
    """One human-only action's prepared estimator and completion predictor (see the module)."""

    def __init__(self, estimator, action: str, dataset, params: dict | None = None):
        from pace_twin.estimators.evaluation import prepare_predictor

        self.action = action
        self.estimator, self.t_bar, self.hybrid = prepare_predictor(estimator, dataset, action, params=params)
        self.dt = float(dataset.reference(action).dt)
        self._update = self.estimator.update

    def start(self) -> None:
        self.estimator.start()

    def update(self, position: np.ndarray) -> tuple[float, float | None]:
        """(phase in [0, 1], confidence or None) after one sample (3,) m."""
        phase = min(max(float(self._update(position)), 0.0), 1.0)
        conf = getattr(self.estimator, "confidence", None)
        return phase, (None if conf is None else float(conf))

    def completion(self, elapsed_s: float, phase: float) -> float:
        """Predicted duration of the action from its start (s), by the hybrid predictor."""
        return float(self.hybrid.predict(elapsed_s, phase))


def _rounded(x: float) -> float | None:
    return None if x != x else round(x, 4)  # NaN (a joint action has no prediction) -> null


class ProgressRecord(NamedTuple):
    """One estimator sample's output (the JSON line of ``live estimate``, see docs/live.md).

    During a joint action (``--actions auto``) the phase is 1 (the human's part is done) and
    ``confidence``, ``completion_s`` and ``remaining_s`` are null (NaN here)."""

    t: float
    sample_counter: int
    action: str
    human_action: int
    phase: float
    confidence: float | None
    elapsed_s: float
    completion_s: float
    remaining_s: float
    filled: bool
    received_ns: int

    def to_json(self) -> dict:
        return {"t": round(self.t, 6), "sample_counter": self.sample_counter, "action": self.action,
                "phase": round(self.phase, 6),
                "confidence": None if self.confidence is None else round(self.confidence, 6),
                "completion_s": _rounded(self.completion_s), "remaining_s": _rounded(self.remaining_s),
                "elapsed_s": round(self.elapsed_s, 4), "filled": self.filled}


class HumanProgress:
    """Where the human is in the task, from grid samples: current action, elapsed time, phase.

    Args:
        models: the :class:`ActionModel` per human-only action followed.
        sequence: the human-action indices (:data:`pace_twin.tasks.chair_assembly.HUMAN_ACTIONS`) to
            go through: one human-only action, or the whole task.
        end_phase: the end-of-action rule's threshold (None: never end; one action followed forever).
    """

    def __init__(self, models: dict[str, ActionModel], sequence: list[int], end_phase: float | None):
        if end_phase is not None and not 0.0 < end_phase <= 1.0:
            raise ValueError(f"--end-phase: expected a phase in (0, 1], got {end_phase!r}")
        self.models = models
        self.sequence = list(sequence)
        self.end_phase = end_phase
        self.position = 0  # index into sequence
        self.started_at: float | None = None  # stream time the current action started
        self.phase = 0.0
        self.done = False
        self.reached_at: float | None = None  # when the human finished its part (reached the joint action)
        self._begin(None)

    @property
    def human_action(self) -> int:
        return self.sequence[min(self.position, len(self.sequence) - 1)]

    @property
    def is_joint(self) -> bool:
        return HUMAN_ACTIONS[self.human_action].is_joint

    def _begin(self, t: float | None) -> None:
        self.started_at, self.phase, self.reached_at = t, 0.0, None
        if not self.is_joint:
            self.models[HUMAN_ACTIONS[self.human_action].name].start()

    def next_action(self, t: float) -> None:
        """Move on to the next action of the sequence at stream time ``t`` (s)."""
        self.position += 1
        if self.position >= len(self.sequence):
            self.done = True
            return
        self._begin(t)

    def elapsed(self, t: float) -> float:
        return 0.0 if self.started_at is None else t - self.started_at

    def step(self, g: GridSample) -> ProgressRecord:
        """Consume one grid sample; a human-only action whose phase reaches ``end_phase`` ends here."""
        if self.started_at is None:
            self.started_at = g.t
        action = HUMAN_ACTIONS[self.human_action]
        elapsed = self.elapsed(g.t)
        if action.is_joint:  # the human's part is done (observation convention: phase 1)
            record = ProgressRecord(g.t, g.sample_counter, action.name, action.index, 1.0, None, elapsed,
                                    float("nan"), float("nan"), g.filled, g.received_ns)
            return record
        model = self.models[action.name]
        phase, confidence = model.update(g.position)
        self.phase = phase
        completion = model.completion(elapsed, phase)
        record = ProgressRecord(g.t, g.sample_counter, action.name, action.index, phase, confidence, elapsed,
                                completion, max(0.0, completion - elapsed), g.filled, g.received_ns)
        if self.end_phase is not None and phase >= self.end_phase:
            self.next_action(g.t + model.dt)
            self.reached_at = g.t
        return record


def _sequence(actions: list[str] | None) -> list[int]:
    if actions is None:
        return [a.index for a in HUMAN_ACTIONS]
    return [HUMAN_ONLY_ACTIONS.index(a) * 2 for a in actions]  # human-only actions sit at 0, 2, 4


class EstimatePipeline:
    """``live estimate``: stream samples in, one :class:`ProgressRecord` per estimator sample out.

    Args:
        estimator: registry name (or factory / instance, see ``build_estimator``).
        actions: ``[action]`` (one action, followed until the stream ends) or None (the task's sequence,
            ``--actions auto``; each joint action then lasts its mean duration, there being no robot).
        dataset: demonstrations (default: the built-in data set).
        end_phase: the end-of-action threshold for ``--actions auto``.
    """

    def __init__(self, estimator: str = "os-dtw-wp", actions: list[str] | None = None, dataset=None, *,
                 end_phase: float = DEFAULT_END_PHASE, params: dict | None = None):
        if dataset is None:
            from pace_twin.data import builtin_dataset

            dataset = builtin_dataset()
        names = HUMAN_ONLY_ACTIONS if actions is None else actions
        self.models = {a: ActionModel(estimator, a, dataset, params) for a in names}
        self.dt = float(dataset.dt)
        self.resampler = TimeCodeResampler(self.dt)
        self.human = HumanProgress(self.models, _sequence(actions), end_phase if actions is None else None)
        from pace_twin.tasks.durations import DurationModel

        self.joint_means = [g[0] for g in DurationModel.load().joint]

    @property
    def done(self) -> bool:
        return self.human.done

    def push(self, sample: StreamSample) -> list[ProgressRecord]:
        """Consume one stream sample; return the records of the grid samples it completes."""
        out = []
        for g in self.resampler.push(sample):
            if self.human.done:
                break
            h = self.human
            if h.is_joint and h.started_at is not None and g.t - h.started_at >= self.joint_means[
                    cast(int, joint_index(h.human_action))] - 1e-9:  # a joint action has an index
                h.next_action(g.t)
                if h.done:
                    break
            out.append(h.step(g))
        return out
