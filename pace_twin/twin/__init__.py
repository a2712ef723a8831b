"""The MuJoCo digital twin: the Panda, the workcell scene, the replayed human hand, skills and episodes.

    from pace_twin.policies import ExplicitQuery
    from pace_twin.policies.twin import TwinRunner
    runner = TwinRunner(ExplicitQuery(), seed=0, phase=False, press_button=True)  # one episode on a seed
    runner.advance(5.0)                          # 5 s of physics and logic
    runner.status()                              # the HUD's numbers
    runner.run()                                 # to the end: the summary dict

The twin resolves no policy names and reads no policy's options: ``pace_twin.policies.twin_runner("pace",
seed=0)`` does that and passes the estimator and options explicitly.

Modules: ``robot`` (the Panda model and its name adapter), ``motion`` (mink IK, ruckig timing),
``scene`` (the workcell composed with MjSpec), ``body`` (the human's kinematic upper body), ``hand`` (the
mocap hand and the parts it places), ``safety`` (speed and separation monitoring), ``sensor`` (the
simulated Xsens hand sensor), ``skills`` (robot skills), ``robot_side`` (the robot's actions checked in
physics, retries, the feeder), ``human_side`` (the replayed human: hand paths, body, sensor,
estimators), ``faults`` (fault injection), ``events`` (the episode's record), ``states``
(the robot's and human's states), ``runner`` (the episode, :class:`Twin`), ``cli`` (``pace-twin twin run |
fit-durations``). A policy runs in the twin through ``PaceTwin-v0`` (:mod:`pace_twin.envs.twin_env`), which
:class:`pace_twin.policies.twin.TwinRunner` wraps.

The names below load on first use: importing this package (or ``pace_twin.twin.cli``) does not import
``mujoco``, so ``pace-twin --help`` stays fast and ``pace-twin render`` can still choose ``MUJOCO_GL``.
"""

from __future__ import annotations

from pace_twin.lazy import lazy_exports

__all__ = [
    # robot and motion (pace_twin.twin.robot, pace_twin.twin.motion)
    "HOME_Q", "PANDA_LIMITS", "PANDA_XML", "JointLimits", "RobotModel", "RobotNames", "attach_panda",
    "load_panda", "panda_spec", "DEFAULT_ACCELERATION_SCALING", "DEFAULT_VELOCITY_SCALING", "IKResult",
    "InverseKinematics", "JointTrajectory", "UnreachableGoalError", "plan", "top_down_rotation",
    # safety and sensing (pace_twin.twin.safety, pace_twin.twin.sensor)
    "SeparationMonitor", "SeparationParams", "SeparationReading", "HandSensor", "add_hand_sensor",
    # scene, hand, skills, episodes
    "CAMERAS", "TIMESTEP", "Scene", "build_scene", "build_spec",
    "HandPath", "ReplayPath", "MinJerkPath", "HoldPath", "FollowPath", "PlacingLogic",
    "HumanBody", "BodyPose", "add_human_body",
    "Skill", "SkillExecutor", "SkillLibrary",
    "Twin", "RobotState", "HumanState",
    "ActionResult", "Feeder", "RobotController", "HumanSide", "Faults", "parse_faults", "EpisodeLog", "robot_duration_spread",
]

#: Public name -> the submodule of ``pace_twin.twin`` that defines it.
_LAZY = {
    **dict.fromkeys(("HOME_Q", "PANDA_LIMITS", "PANDA_XML", "JointLimits", "RobotModel", "RobotNames",
                     "attach_panda", "load_panda", "panda_spec"), "robot"),
    **dict.fromkeys(("DEFAULT_ACCELERATION_SCALING", "DEFAULT_VELOCITY_SCALING", "IKResult",
                     "InverseKinematics", "JointTrajectory", "UnreachableGoalError", "plan",
                     "top_down_rotation"), "motion"),
    **dict.fromkeys(("SeparationMonitor", "SeparationParams", "SeparationReading"), "safety"),
    **dict.fromkeys(("HandSensor", "add_hand_sensor"), "sensor"),
    **dict.fromkeys(("CAMERAS", "TIMESTEP", "Scene", "build_scene", "build_spec"), "scene"),
    **dict.fromkeys(("HandPath", "ReplayPath", "MinJerkPath", "HoldPath", "FollowPath", "PlacingLogic"), "hand"),
    **dict.fromkeys(("HumanBody", "BodyPose", "add_human_body"), "body"),
    **dict.fromkeys(("Skill", "SkillExecutor", "SkillLibrary"), "skills"),
    "Twin": "runner",
    **dict.fromkeys(("RobotState", "HumanState"), "states"),
    **dict.fromkeys(("ActionResult", "Feeder", "RobotController"), "robot_side"),
    "HumanSide": "human_side",
    **dict.fromkeys(("Faults", "parse_faults"), "faults"),
    **dict.fromkeys(("EpisodeLog", "robot_duration_spread"), "events"),
}


__getattr__ = lazy_exports(__name__, _LAZY, globals())


def __dir__() -> list[str]:
    return sorted(set(__all__) | set(globals()))
