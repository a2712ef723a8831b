"""The progress HUD drawn over each frame: what the human does, how far along, what the robot decided.

The panel sits in the top-left corner (:func:`hud_box`), translucent dark, with from top to bottom:
policy name and simulated time; current human action; estimated phase and true phase as two bars;
predicted duration of the current human action (the completion-time prediction, in s); robot state;
last decision; running wait totals (human and robot, summed over the joint actions); cubes sorted.
Everything scales with the frame height (legible from about 320x240 up).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np

__all__ = ["draw_hud", "hud_box"]

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_ROWS = 9
_TEXT = (235, 235, 235)
_DIM = (150, 150, 150)
_ESTIMATE = (255, 160, 40)  # RGB orange: the estimator's phase
_TRUTH = (80, 200, 90)  # RGB green: the true phase
_DECISIONS = {0: "continue", 1: "assist"}


def hud_box(width: int, height: int) -> tuple[int, int, int, int]:
    """Pixel box ``(x0, y0, x1, y1)`` (x1, y1 exclusive) that :func:`draw_hud` draws into."""
    s = height / 480.0
    margin = max(2, round(6 * s))
    return margin, margin, margin + round(min(0.5 * width, 300 * s)), margin + round((_ROWS * 17 + 8) * s)


def _fmt_seconds(value: Any) -> str:
    return "--" if value is None else f"{float(value):.1f} s"


def _fmt_phase(value: Any) -> str:
    return "--" if value is None else f"{float(value):.2f}"


def _wait_totals(waits: Any) -> tuple[float, float]:
    if not isinstance(waits, Mapping):
        return 0.0, 0.0
    human = sum(float(w.get("human_wait", 0.0)) for w in waits.values() if isinstance(w, Mapping))
    robot = sum(float(w.get("robot_wait", 0.0)) for w in waits.values() if isinstance(w, Mapping))
    return human, robot


def draw_hud(frame: np.ndarray, status: Mapping[str, Any]) -> np.ndarray:
    """Draw the HUD for ``status`` (a ``TwinRunner.status()`` dict) onto ``frame`` in place.

    Args:
        frame: RGB image ``(H, W, 3) uint8``, at least 16x16.
        status: keys ``time`` (s), ``policy``, ``estimator`` (name or None: shown beside the policy),
            ``human_action`` (name or None), ``phase_estimate`` and
            ``phase_true`` (in [0, 1] or None), ``predicted_completion_s`` (s or None), ``robot_state``,
            ``last_decision`` (0 continue / 1 assist / None), ``waits`` (``{"A1": {"human_wait": s,
            "robot_wait": s}, ...}``), ``cubes_sorted``. Missing values are shown as ``--``.

    Returns:
        ``frame``, for chaining.
    """
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"frame: expected an (H, W, 3) uint8 image, got shape {frame.shape} {frame.dtype}")
    height, width = frame.shape[:2]
    x0, y0, x1, y1 = hud_box(width, height)
    x1, y1 = min(x1, width), min(y1, height)
    roi = frame[y0:y1, x0:x1]
    roi[:] = (roi.astype(np.uint16) * 2 // 7).astype(np.uint8)  # darken to ~30 %: text stays readable

    s = height / 480.0
    scale = 0.42 * s
    thick = 1
    line = 17 * s
    pad = round(6 * s)

    def text(row: int, content: str, colour=_TEXT, x: int | None = None) -> None:
        baseline = round(y0 + pad + line * (row + 0.75))
        cv2.putText(frame, content, (x if x is not None else x0 + pad, baseline), _FONT, scale, colour, thick, cv2.LINE_AA)

    def bar(row: int, label: str, value: Any, colour) -> None:
        text(row, label, _DIM)
        bx0, bx1 = x0 + pad + round(40 * s), x1 - pad - round(42 * s)
        by0 = round(y0 + pad + line * (row + 0.2))
        by1 = round(y0 + pad + line * (row + 0.85))
        cv2.rectangle(frame, (bx0, by0), (bx1, by1), _DIM, 1)
        if value is not None:
            fill = bx0 + round((bx1 - bx0) * float(np.clip(value, 0.0, 1.0)))
            if fill > bx0:
                cv2.rectangle(frame, (bx0, by0), (fill, by1), colour, -1)
        text(row, _fmt_phase(value), colour, x=bx1 + round(5 * s))

    policy = status.get("policy") or "--"
    estimator = status.get("estimator")
    title = f"{policy} / {estimator}" if estimator else f"{policy}"
    text(0, title if len(title) <= 34 else title[:33] + "~", (255, 255, 255))
    text(0, f"t = {_fmt_seconds(status.get('time'))}", _TEXT, x=x1 - pad - round(95 * s))
    action = status.get("human_action")
    text(1, f"human: {str(action).replace('_', ' ') if action else '--'}")
    bar(2, "est", status.get("phase_estimate"), _ESTIMATE)
    bar(3, "true", status.get("phase_true"), _TRUTH)
    text(4, f"predicted duration: {_fmt_seconds(status.get('predicted_completion_s'))}")
    text(5, f"robot: {status.get('robot_state') or '--'}")
    decision = status.get("last_decision")
    text(6, f"decision: {_DECISIONS.get(decision, '--') if decision is not None else '--'}")
    human_wait, robot_wait = _wait_totals(status.get("waits"))
    text(7, f"wait: human {human_wait:.1f} s  robot {robot_wait:.1f} s")
    text(8, f"cubes sorted: {status.get('cubes_sorted', '--')}")
    return frame
