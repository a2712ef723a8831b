"""The JSON-lines messages ``live assist`` publishes: schema version 1 (documented in docs/live.md).

Every line is one JSON object with ``schema_version`` (this module's :data:`SCHEMA_VERSION`) and
``type``:

- ``decision``: the policy's decision at a robot decision point (the integration point for a robot
  controller: on ``assist``, prepare ``joint_action``; on ``continue``, run the next sorting move);
- ``event``: a change of the collaboration's state (the human finished its part, the robot is prepared,
  a joint action started or ended, homing ended);
- ``summary``: the last line: waits per joint action, cost, decisions, receiver counters.

:data:`SCHEMA` is a JSON Schema (draft 2020-12) of one line; :func:`validate` checks a line against it
with ``jsonschema`` when installed (the tests do). A change that removes or renames a field, or changes
its meaning, increments :data:`SCHEMA_VERSION`; adding an optional field does not.
"""

from __future__ import annotations

from pace_twin.tasks.chair_assembly import JOINT_IDS

__all__ = ["SCHEMA_VERSION", "SCHEMA", "EVENTS", "DECISIONS", "validate"]

SCHEMA_VERSION = 1
DECISIONS = ("continue", "assist")
EVENTS = ("human_reached", "robot_prepared", "joint_started", "joint_ended", "homing_ended")

_number = {"type": "number"}
_time = {"type": "number", "description": "stream time, s (the time code of the sample it was decided on)"}
_joint = {"type": ["string", "null"], "enum": [*JOINT_IDS, None]}

_DECISION = {
    "type": "object",
    "required": ["schema_version", "type", "t", "sample_counter", "decision_index", "decision", "action",
                 "joint_action", "policy", "observation", "robot_state", "latency_ms"],
    "properties": {
        "schema_version": {"const": SCHEMA_VERSION},
        "type": {"const": "decision"},
        "t": _time,
        "decision_time": {"type": "number", "description": "the robot's decision point, s (<= t)"},
        "sample_counter": {"type": "integer", "minimum": 0},
        "decision_index": {"type": "integer", "minimum": 0},
        "decision": {"enum": list(DECISIONS)},
        "action": {"enum": [0, 1]},
        "joint_action": _joint,
        "policy": {"type": "string"},
        "robot_state": {"enum": ["sorting", "homing"]},
        "latency_ms": {"type": "number", "minimum": 0},
        "observation": {
            "type": "object",
            "required": ["last_robot_action", "human_action", "human_action_index", "elapsed_s", "phase"],
            "properties": {
                "last_robot_action": {"type": "integer", "minimum": 0, "maximum": 3},
                "human_action": {"type": "string"},
                "human_action_index": {"type": "integer", "minimum": 0, "maximum": 5},
                "elapsed_s": {"type": "number", "minimum": 0},
                "phase": {"type": "number", "minimum": 0, "maximum": 1},
            },
            "additionalProperties": False,
        },
    },
    "additionalProperties": False,
}

_EVENT = {
    "type": "object",
    "required": ["schema_version", "type", "t", "event", "joint_action"],
    "properties": {
        "schema_version": {"const": SCHEMA_VERSION},
        "type": {"const": "event"},
        "t": _time,
        "event": {"enum": list(EVENTS)},
        "joint_action": _joint,
    },
    "additionalProperties": False,
}

_WAITS = {"type": "object", "additionalProperties": {
    "type": "object", "required": ["human_wait", "robot_wait"],
    "properties": {"human_wait": _number, "robot_wait": _number}}}

_SUMMARY = {
    "type": "object",
    "required": ["schema_version", "type", "t", "complete", "decisions", "waits", "cost", "policy", "counters"],
    "properties": {
        "schema_version": {"const": SCHEMA_VERSION},
        "type": {"const": "summary"},
        "t": _time,
        "complete": {"type": "boolean", "description": "the last joint action is done"},
        "decisions": {"type": "integer", "minimum": 0},
        "waits": _WAITS,
        "cost": _number,
        "lam": _number,
        "policy": {"type": "string"},
        "seed": {"type": "integer"},
        "counters": {"type": "object", "additionalProperties": {"type": "integer"}},
    },
    "additionalProperties": False,
}

SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": f"https://pace-twin/live-assist/v{SCHEMA_VERSION}",
    "title": f"pace-twin live assist message, schema version {SCHEMA_VERSION}",
    "oneOf": [_DECISION, _EVENT, _SUMMARY],
}


def validate(message: dict) -> None:
    """Raise ``jsonschema.ValidationError`` if ``message`` is not a valid line of this schema."""
    import jsonschema

    jsonschema.validate(message, SCHEMA)
