"""``pace_twin/PaceAssembly-v0``: the PACE collaboration POMDP (paper 2.4, docs/methods.md section 3).

The robot sorts cubes; at the end of each sorting move (and of each homing action) the policy decides
0 (one more sorting move) or 1 (assist: prepare the next joint action, do it with the human, home). The
human runs the six chair-assembly actions back to back and waits at each joint action until the robot
is prepared. Reward per decision: ``-(robot idle + lam * human idle)`` during that transition; an
episode ends when the last joint action is done, so its return is ``-cost``.

Everything random is drawn at ``reset``: the durations (:class:`~pace_twin.tasks.timeline.EpisodeDurations`),
the demonstration replayed for each human-only action, and the initial state, from a generator seeded by
the reset's seed (or, for a seedless reset, by a draw from the env's own generator): the same seed gives
the same episode whatever came before, and every policy faces the same world on it. Those draws are
:func:`pace_twin.tasks.timeline.draw_episode`'s, which the physics twin calls with the same seed to face the
same human timings. ``info`` at reset
carries the whole sampled timeline (``info["timeline"]``), which is how the oracle gets its hindsight.
"""

from __future__ import annotations

import math
from typing import cast

import gymnasium as gym
import numpy as np

from pace_twin.data.durations import default_durations
from pace_twin.data.trajectory import REPLAY_SPLITS
from pace_twin.envs._phase import PhaseStreams, sample_count, shared_streams
from pace_twin.envs.registration import MAX_DECISIONS, RENDER_FPS
from pace_twin.envs.spaces import action_space, observation_space
from pace_twin.estimators.registry import DEFAULT_ESTIMATOR
from pace_twin.tasks.chair_assembly import HUMAN_ACTIONS, HUMAN_ONLY_ACTIONS, JOINT_ACTIONS
from pace_twin.tasks.cube_sorting import ROBOT_TASK_ACTIONS
from pace_twin.tasks.durations import DurationModel
from pace_twin.tasks.observation import decision, encode_observation
from pace_twin.tasks.records import StepInfo
from pace_twin.tasks.timeline import Collaboration, EpisodeDurations, _draw_episode

__all__ = ["PaceAssemblyEnv", "default_durations", "DEFAULT_ESTIMATOR"]

_HUD_CANVAS = (640, 480)
_IS_JOINT = tuple(a.is_joint for a in HUMAN_ACTIONS)  # by human action index
_LAST_JOINT = len(JOINT_ACTIONS) - 1  # (width, height) the rgb_array HUD is drawn at, then cropped to its panel


class PaceAssemblyEnv(gym.Env):
    """The abstract collaboration POMDP.

    Args:
        estimator: progress-estimator registry name (default ``"os-dtw-wp"``, tuned per action).
        estimator_params: keyword parameters overriding the estimator's tuned defaults.
        phase: False for PACE w/o phase (phase entry 0; no estimator runs).
        lam: weight of human idle time in the cost (default 3).
        split: which demonstrations the episodes replay: ``train`` (policy training), ``validation``,
            ``training`` or ``test``.
        dataset: a :class:`pace_twin.data.Dataset` (default: the built-in one).
        durations: a :class:`DurationModel` (default: :func:`default_durations` of ``split``).
        max_decisions: decisions after which an unfinished episode is truncated (the registered spec's
            ``max_episode_steps`` is 100 too: pass ``max_episode_steps=`` to ``gym.make`` with a larger one).
        render_mode: ``"ansi"`` (``render()`` returns the state as text), ``"rgb_array"`` (the twin's
            progress HUD drawn from the state: what ``stable_baselines3``'s ``make_vec_env`` asks for) or None.
        info: False: ``reset`` and ``step`` return an empty ``info`` and build none (PPO training: learning
            reads none, and SB3's DummyVecEnv deep-copies every one); observations, rewards and flags are
            the same.

    Observation (12,) float32 and ``Discrete(2)`` actions: see :mod:`pace_twin.envs.spaces`.
    ``info``: a :class:`~pace_twin.tasks.records.StepInfo`: ``waits`` (per joint action running human/robot
    wait, s), ``time`` (s since the human started), ``human_action`` (index), ``human_action_end`` (true
    end of the current human action, s, None while the human waits at a joint action), ``elapsed``,
    ``phase`` (estimate), ``phase_true`` (elapsed / true duration), ``decision_count``, ``joint_action``
    (index of the next joint action), ``cost`` (running total); after a step ``robot_idle`` and
    ``human_idle`` (that transition's, s); at reset also ``timeline`` (the episode's durations as a dict),
    ``demonstrations`` (index per human-only action) and ``episode_seed``.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, estimator: str = DEFAULT_ESTIMATOR, estimator_params: dict | None = None, phase: bool = True,
                 lam: float = 3.0, split: str = "train", dataset=None, durations: DurationModel | None = None,
                 max_decisions: int = MAX_DECISIONS, render_mode: str | None = None, info: bool = True):
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        if split not in REPLAY_SPLITS:
            raise ValueError(f"split: expected one of {', '.join(REPLAY_SPLITS)}, got {split!r}")
        if not (isinstance(lam, (int, float)) and math.isfinite(lam) and lam > 0):
            raise ValueError(f"lam: expected a finite weight > 0, got {lam!r}")
        if not (isinstance(max_decisions, int) and max_decisions >= 1):
            raise ValueError(f"max_decisions: expected an integer >= 1, got {max_decisions!r}")
        if dataset is None:
            from pace_twin.data import builtin_dataset

            dataset = builtin_dataset()
        self.dataset = dataset
        self.split = split
        self.estimator = estimator
        self.estimator_params = dict(estimator_params or {})
        self.use_phase = bool(phase)
        self.with_info = bool(info)
        self.lam = float(lam)
        self.max_decisions = max_decisions
        self.durations = durations if durations is not None else default_durations(dataset, split)
        self.n_demos = {a: len(dataset.split(a, split)) for a in HUMAN_ONLY_ACTIONS}
        for action, n in self.n_demos.items():
            if n == 0:
                raise ValueError(f"split {split!r}: no demonstrations of action {action!r}")
        self.dt = {a: float(dataset.reference(a).dt) for a in HUMAN_ONLY_ACTIONS}
        self.streams = shared_streams(dataset, split, estimator, self.estimator_params) if self.use_phase else None
        self.observation_space = observation_space()
        self.action_space = action_space()
        self.episode: EpisodeDurations | None = None
        self.demonstrations: dict[str, int] = {}
        self._sim: Collaboration | None = None
        self._cost = 0.0
        self._info: StepInfo | None = None
        self._last_decision: int | None = None
        self._episode_streams: dict[str, tuple[np.ndarray, float, int]] = {}  # this episode's, by action

    # -- gymnasium API -------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # draw_episode's draws; n_demos was checked at construction
        draw = _draw_episode(self.np_random, self.durations, self.n_demos, n_robot_moves=self.max_decisions + 1)
        episode_seed, self.demonstrations, self.episode = draw
        self._sim = Collaboration(self.episode, lam=self.lam, max_decisions=self.max_decisions)
        self._cost = 0.0
        self._episode_streams = {}
        self._last_decision = None
        if not self.with_info:
            self._info = None
            return self._observation()[0], {}
        obs, info = self._observe()
        info["timeline"] = self.episode.to_dict()
        info["demonstrations"] = dict(self.demonstrations)
        info["episode_seed"] = episode_seed
        self._info = info
        return obs, info

    def step(self, action):
        if self._sim is None:
            raise RuntimeError("PaceAssemblyEnv.step: call reset() first")
        if self._sim.done or self._sim.truncated:
            raise RuntimeError("PaceAssemblyEnv.step: the episode is over; call reset()")
        a = decision(action)
        tr = self._sim.decide(a)
        self._last_decision = a
        self._cost -= tr.reward
        if not self.with_info:
            return self._observation()[0], float(tr.reward), tr.terminated, self._sim.truncated, {}
        obs, info = self._observe()
        info["robot_idle"], info["human_idle"] = tr.robot_idle, tr.human_idle
        self._info = info
        return obs, float(tr.reward), tr.terminated, self._sim.truncated, info

    def render(self):
        """The state at the current decision: three lines of text (``"ansi"``), or the twin's progress HUD
        drawn from it (``"rgb_array"``, ``(174, 312, 3) uint8``; no physics picture in this environment)."""
        if self.render_mode is None:
            return None
        if self._sim is None:
            raise RuntimeError("PaceAssemblyEnv.render: call reset() first")
        i = self._info if self._info is not None else self._observe()[1]  # (info=False keeps none)
        human = HUMAN_ACTIONS[i["human_action"]]
        last = ROBOT_TASK_ACTIONS[self._sim.last_robot_action].name
        if self.render_mode == "rgb_array":
            from pace_twin.view.hud import draw_hud, hud_box  # OpenCV only (no GL)

            status = {"time": i["time"], "policy": self.spec.id if self.spec is not None else "PaceAssembly-v0",
                      "human_action": human.name, "phase_estimate": i["phase"] if self.use_phase else None,
                      "phase_true": i["phase_true"], "predicted_completion_s": None,
                      "robot_state": f"decides after {last}", "last_decision": self._last_decision,
                      "waits": i["waits"], "cubes_sorted": self._sim.k}
            margin, _, x1, y1 = hud_box(*_HUD_CANVAS)
            frame = draw_hud(np.full((_HUD_CANVAS[1], _HUD_CANVAS[0], 3), 40, np.uint8), status)
            height, width = 2 * math.ceil((y1 + margin) / 2), 2 * math.ceil((x1 + margin) / 2)  # even, for video
            return np.ascontiguousarray(frame[:height, :width])
        doing = (f"{human.name} (waits for the robot {i['elapsed']:.1f} s)" if human.is_joint else
                 f"{human.name} {i['elapsed']:.1f} s in, phase {i['phase']:.2f} (true {i['phase_true']:.2f})")
        waits = "  ".join(f"{jid} human {w['human_wait']:.1f} s robot {w['robot_wait']:.1f} s"
                          for jid, w in i["waits"].items())
        return (f"t {i['time']:7.1f} s  decision {i['decision_count']}  human: {doing}\n"
                f"robot: last sorting move {last}, next joint action {JOINT_ACTIONS[i['joint_action']].id}\n"
                f"waits: {waits}  cost {i['cost']:.2f}\n")

    # -- helpers -------------------------------------------------------------------------------------
    def _observation(self) -> tuple[np.ndarray, int, float, float | None, float, float]:
        """``(obs, human action index, elapsed, its end or None, phase, true phase)`` at the current decision."""
        sim, episode = cast(Collaboration, self._sim), cast(EpisodeDurations, self.episode)  # set by reset()
        j, elapsed, end = sim.human_state()
        if _IS_JOINT[j]:
            phase, phase_true = 1.0, 1.0
        else:
            duration = episode.human[j]
            phase_true = min(1.0, elapsed / duration)
            phase = self._phase(HUMAN_ACTIONS[j].name, elapsed, duration) if self.use_phase else 0.0
        return encode_observation(sim.last_robot_action, j, elapsed, phase, self.use_phase), j, elapsed, end, \
            phase, phase_true

    def _observe(self) -> tuple[np.ndarray, StepInfo]:
        obs, j, elapsed, end, phase, phase_true = self._observation()
        sim = cast(Collaboration, self._sim)
        info: StepInfo = {"waits": sim.waits(), "time": sim.t, "human_action": j, "human_action_end": end,
                          "elapsed": elapsed, "phase": phase, "phase_true": phase_true,
                          "decision_count": sim.decision_count, "joint_action": min(sim.l, _LAST_JOINT),
                          "cost": self._cost}
        return obs, info

    def _phase(self, action: str, elapsed: float, duration: float) -> float:
        # the action's stream is looked up once per episode (its demonstration and duration are fixed)
        entry = self._episode_streams.get(action)
        if entry is None:
            dt = self.dt[action]
            n = sample_count(duration, dt)
            stream = cast(PhaseStreams, self.streams).stream(action, self.demonstrations[action], n)  # use_phase
            entry = self._episode_streams[action] = (stream, dt, n)
        stream, dt, n = entry
        revealed = min(n, int(math.floor(elapsed / dt + 1e-9)) + 1)
        return float(stream[revealed - 1])
