"""``pace_twin/PaceTwin-v0``: the PACE decision problem inside the MuJoCo twin (issue 6, section 5).

Same observation and action spaces as ``PaceAssembly-v0`` (:mod:`pace_twin.envs.spaces`); a decision at
the end of each sorting move and of each homing action; the phase comes from the estimator reading the
mocap hand's position from physics at 10 Hz; waits are measured in physics time. ``info`` has the keys of
the abstract environment (``waits``, ``time``, ``human_action``, ``human_action_end``, ``elapsed``,
``phase``, ``phase_true``, ``decision_count``, ``joint_action``, ``cost``), plus ``cubes_sorted`` and
``robot_state`` and ``end_reason``; at reset also ``timeline`` (the episode's nominal plan, what the oracle
plans on; the physics decides what really happens), ``demonstrations`` and ``episode_seed``. The policies of
the PACE issue run unchanged (``pace_twin.policies.evaluate(..., env_id="pace_twin/PaceTwin-v0")``).

This is the one driver of a policy in physics: :meth:`PaceTwinEnv.step` is where a decision is applied.
:meth:`PaceTwinEnv.stepping` is the same reset or step in a pausable form (a generator that stops at
the simulated times sent to it), which :class:`pace_twin.twin.TwinRunner` uses so that a renderer can
take frames at 30 fps of simulated time, or a live stream set the pace, between two decisions; a
generator rather than a callback, because two episodes rendered side by side must advance in lockstep.
Faults (``faults={"grasp_slip": p, "part_offset": m, "hand_late": s}``, :mod:`pace_twin.twin.faults`),
the explicit query's button press (``press_button``), the hand-over point and the watchdog on simulated
time (``max_sim_time_s``) are keyword arguments of the environment.

``render_mode="rgb_array"``: ``render()`` returns the current picture ``(height, width, 3) uint8`` from
``camera`` with the progress HUD, drawn by :mod:`pace_twin.render` (off-screen EGL, OSMesa fallback, so
no display is needed), one frame per step at ``metadata["render_fps"]`` (the inverse of the decision
period), which ``gymnasium.wrappers.RecordVideo`` records. For a smooth video at 30 frames per second of
simulated time use :func:`pace_twin.render.render_episode` (``pace-twin render``).
"""

from __future__ import annotations

import math

import gymnasium as gym

from pace_twin.data.trajectory import REPLAY_SPLITS
from pace_twin.envs.registration import MAX_DECISIONS, RENDER_FPS
from pace_twin.envs.spaces import action_space, observation_space
from pace_twin.tasks.observation import decision

__all__ = ["PaceTwinEnv"]



class PaceTwinEnv(gym.Env):
    """The collaboration POMDP stepped in physics.

    Args:
        estimator: progress-estimator name (default ``"os-dtw-wp"``).
        estimator_params: keyword parameters overriding its tuned defaults.
        phase: False for PACE w/o phase (phase entry 0, no estimator runs).
        lam: weight of human idle time in the cost (default 3).
        split: the demonstrations the human replays.
        dataset: a :class:`pace_twin.data.Dataset` (default: the built-in one).
        durations: accepted for compatibility with ``PaceAssembly-v0`` and ignored: in the twin every
            duration comes from the motion and the replayed demonstrations.
        max_decisions: decisions after which an unfinished episode is truncated.
        demonstrations: ``{action: Trajectory}`` replayed instead of drawn ones (e.g. short ones).
        robot_xml: another Panda MJCF (Menagerie names).
        press_button: the human presses the assistance button at each joint action (explicit query).
        faults: ``{"grasp_slip": p, "part_offset": m, "hand_late": s}`` (any subset; None: none).
        handover_point: (3,) m where the robot offers a key (default ``workcell.HANDOVER_POINT``).
        max_sim_time_s: the watchdog: an episode still running after this much simulated time ends.
        part_welds: the chair parts whose robot grasp engages a weld once it holds (None: all; the others are
            carried by friction alone).
        unstretched: replay the drawn demonstrations at their recorded durations (default: time-warped to
            the durations ``PaceAssembly-v0`` draws on the same seed).
        sensor: the hand sensor the estimator reads: ``"xsens"`` (default) or ``"ideal"``.
        twin_factory: builds the :class:`pace_twin.twin.Twin` (default: the class itself); the live twin
            passes one whose human follows a stream.
        render_mode: ``"rgb_array"`` or None.
        camera: the twin camera ``render()`` shows (``overview``, ``shoulder``, ``assembly``).
        width, height: the rendered frame's size in pixels.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, estimator: str | None = None, estimator_params: dict | None = None, phase: bool = True,
                 lam: float = 3.0, split: str = "test", dataset=None, durations=None,
                 max_decisions: int = MAX_DECISIONS, demonstrations: dict | None = None, robot_xml=None,
                 press_button: bool = False, faults: dict | None = None, handover_point=None,
                 max_sim_time_s: float | None = None, part_welds=None, unstretched: bool = False,
                 sensor: str = "xsens", twin_factory=None,
                 render_mode: str | None = None, camera: str = "overview", width: int = 640, height: int = 480):
        super().__init__()
        if split not in REPLAY_SPLITS:
            raise ValueError(f"split: expected one of {', '.join(REPLAY_SPLITS)}, got {split!r}")
        if not (isinstance(lam, (int, float)) and math.isfinite(lam) and lam > 0):
            raise ValueError(f"lam: expected a finite weight > 0, got {lam!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self._renderer = None
        self._gl_error: Exception | None = None
        if render_mode is not None:
            from pace_twin.view import GLUnavailableError, RenderSettings, configure

            self._render_settings = RenderSettings(width=width, height=height)
            try:
                configure()  # the GL backend, before pace_twin.twin imports mujoco
            except GLUnavailableError as exc:  # raised by render(): SB3's make_vec_env asks for rgb_array anyway
                self._gl_error = exc
        from pace_twin.twin.runner import MAX_SIM_TIME_S, Twin

        del durations  # the twin measures its own
        factory = twin_factory or Twin
        self.twin = factory(dataset=dataset, split=split, estimator=estimator, estimator_params=estimator_params,
                            phase=phase, lam=lam, max_decisions=max_decisions, demonstrations=demonstrations,
                            robot_xml=robot_xml, press_button=press_button, faults=faults,
                            handover_point=handover_point, unstretched=unstretched, sensor=sensor,
                            **({} if part_welds is None else {"part_welds": part_welds}),
                            max_sim_time_s=MAX_SIM_TIME_S if max_sim_time_s is None else max_sim_time_s)
        if render_mode is not None and camera not in self.twin.scene.camera_names:
            raise ValueError(f"camera={camera!r}: expected one of {', '.join(self.twin.scene.camera_names)}")
        self.camera = camera
        self.observation_space = observation_space()
        self.action_space = action_space()
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, _, _, _, info = _finish(self.stepping(seed=seed, options=options, reset=True))
        return obs, info

    def step(self, action):
        return _finish(self.stepping(action))

    def stepping(self, action=None, *, seed: int | None = None, options: dict | None = None, reset: bool = False):
        """:meth:`step` (or with ``reset=True`` :meth:`reset`) as a generator that pauses in simulated time.

        It yields the episode time each time it pauses; send it the episode time (s) to run to next (it runs
        to the next decision point, or the end, if that comes first). It returns ``(observation, reward,
        terminated, truncated, info)`` (reward 0 for a reset) once the decision point or the end is reached.
        """
        twin = self.twin
        if reset:
            super().reset(seed=seed)
            episode_seed = int(self.np_random.integers(0, 2**63 - 1)) if seed is None else int(seed)
            twin.reset(episode_seed)
            self._pending = (0.0, 0.0)
            self._started = True
        else:
            if not self._started:
                raise RuntimeError("PaceTwinEnv.step: call reset() first")
            if twin.done or twin.truncated:
                raise RuntimeError("PaceTwinEnv.step: the episode is over; call reset()")
            twin.decide(decision(action))
        target = yield twin.time
        while not twin.run_until(target):
            target = yield twin.time
        robot_idle, human_idle, _ = twin.charge()
        info = twin.info()
        if reset:  # idle before the first decision joins its transition
            self._pending = (robot_idle, human_idle)
            info["timeline"] = twin.timeline.to_dict()
            info["demonstrations"] = {a: {"subject": t.subject, "trial": t.trial}
                                      for a, t in twin.trajectories.items()}
            info["episode_seed"] = twin.seed
            return twin.observation(), 0.0, bool(twin.done), bool(twin.truncated), info
        robot_idle += self._pending[0]
        human_idle += self._pending[1]
        self._pending = (0.0, 0.0)
        reward = -(robot_idle + twin.ledger.lam * human_idle)
        info["robot_idle"], info["human_idle"] = robot_idle, human_idle
        return twin.observation(), float(reward), bool(twin.done), bool(twin.truncated), info

    def render(self):
        """``render_mode="rgb_array"``: the current picture with the HUD, ``(height, width, 3) uint8``."""
        if self.render_mode != "rgb_array":
            return None
        if not self._started:
            raise RuntimeError("PaceTwinEnv.render: call reset() first")
        from pace_twin.view import FrameRenderer, draw_hud

        if self._gl_error is not None:
            raise self._gl_error
        if self._renderer is None:
            self._renderer = FrameRenderer(self.twin.model, self._render_settings)
        frame = self._renderer.render(self.twin.data, self.camera)
        return draw_hud(frame, self.twin.status(self.spec.id if self.spec is not None else "PaceTwin-v0"))

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


def _finish(stepping):
    """Run a :meth:`PaceTwinEnv.stepping` generator to its decision point; its return value."""
    next(stepping)
    try:
        stepping.send(math.inf)
    except StopIteration as stop:
        return stop.value
    raise RuntimeError("PaceTwinEnv.stepping: paused before its decision point at an infinite target")
