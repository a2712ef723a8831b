"""A policy in the physics twin: resolve it, read what it needs, and run it through ``PaceTwin-v0``.

:class:`TwinRunner` is the one way the suites, the command line, the renderer and the live twin run a
policy in physics: it holds a :class:`pace_twin.envs.twin_env.PaceTwinEnv` and applies every decision
through its ``step`` (in the pausable form ``stepping``). The twin (:mod:`pace_twin.twin`) knows nothing of
policy names: the runner takes a policy object and the estimator, the phase switch and the button press
as arguments; :func:`twin_options` is the one place that derives them from a policy (its ``env_kwargs``,
and the explicit query's button).
"""

from __future__ import annotations

import time as _time
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:
    import mujoco

__all__ = ["resolve", "twin_options", "twin_runner", "run_twin_episode", "TwinRunner"]


def resolve(policy):
    """A policy object: ``policy`` itself, or :func:`pace_twin.policies.make` of a name."""
    if isinstance(policy, str):
        from pace_twin.policies import make

        return make(policy)
    return policy


def twin_options(policy, estimator: str | None = None, estimator_params: dict | None = None) -> dict[str, Any]:
    """The twin's keyword arguments for ``policy`` (an object): ``estimator``, ``estimator_params`` and
    ``phase`` from its ``env_kwargs`` unless given, ``press_button`` for the explicit query."""
    kwargs = dict(getattr(policy, "env_kwargs", {}) or {})
    return {"estimator": estimator or kwargs.get("estimator"),
            "estimator_params": estimator_params if estimator_params is not None else kwargs.get("estimator_params"),
            "phase": bool(kwargs.get("phase", True)),
            "press_button": getattr(policy, "name", None) == "explicit"}


def twin_runner(policy, seed: int, *, estimator: str | None = None, estimator_params: dict | None = None,
                **kwargs):
    """A :class:`TwinRunner` of ``policy`` (a name or an object) on ``seed``.

    ``estimator``, ``estimator_params`` override what the policy asks for; ``kwargs`` (``dataset``,
    ``split``, ``lam``, ``max_decisions``, ``demonstrations``, ``robot_xml``, ``faults``,
    ``handover_point``, ``max_sim_time_s``) go to the environment.
    """
    policy = resolve(policy)
    return TwinRunner(policy, seed, **twin_options(policy, estimator, estimator_params), **kwargs)


def run_twin_episode(policy, seed: int, **kwargs) -> dict:
    """One seed headless, to the end: the summary dict (what ``pace-twin twin run`` writes)."""
    return twin_runner(policy, seed, **kwargs).run()


class TwinRunner:
    """One episode of ``policy`` in the twin on ``seed``, stepped in simulated time.

    The runner holds a :class:`pace_twin.envs.twin_env.PaceTwinEnv` and applies the policy's decisions
    only through it: :meth:`advance` runs ``PaceTwinEnv.step`` in its pausable form
    (:meth:`~pace_twin.envs.twin_env.PaceTwinEnv.stepping`), which stops at the simulated times asked for
    (a renderer's frames at 30 fps of simulated time, a live stream's pace) and goes on where it stopped.

    Args:
        policy: a policy object (``name``, ``reset(seed)``, ``act(obs, info)``); names are resolved by the
            caller (:func:`pace_twin.policies.twin.twin_runner` does it and reads the options from the
            policy).
        seed: the episode's seed.
        env_kwargs: the environment's keyword arguments (``dataset``, ``split``, ``estimator``,
            ``estimator_params``, ``phase``, ``press_button``, ``lam``, ``max_decisions``, ``demonstrations``,
            ``robot_xml``, ``faults``, ``handover_point``, ``max_sim_time_s``).

    Attributes: ``env``, ``twin``, ``model``, ``data`` (MjModel, MjData), ``time`` (s since the human
    started), ``done``, ``camera_names``. ``twin_factory`` builds the :class:`~pace_twin.twin.Twin` (None:
    the class itself; a subclass may drive the human otherwise, as :mod:`pace_twin.live.twin` does from a
    live stream).
    """

    twin_factory: Callable[..., Any] | None = None  # PaceTwinEnv's default: pace_twin.twin.Twin

    def __init__(self, policy, seed: int, **env_kwargs):
        if isinstance(policy, str):
            raise TypeError(f"policy: expected a policy object, got the name {policy!r} (resolve it with "
                            "pace_twin.policies.twin.twin_runner or pace_twin.policies.make)")
        from pace_twin.envs.twin_env import PaceTwinEnv

        self.policy = policy
        self.seed = int(seed)
        t0 = _time.perf_counter()
        self.env = PaceTwinEnv(twin_factory=self.twin_factory, **env_kwargs)
        self.twin = self.env.twin
        self._stepping = self.env.stepping(seed=self.seed, reset=True)
        next(self._stepping)
        self.policy.reset(seed=self.seed)
        self._over = False
        self._wall = _time.perf_counter() - t0

    @property
    def model(self) -> mujoco.MjModel:
        return self.twin.model

    @property
    def data(self) -> mujoco.MjData:
        return self.twin.data

    @property
    def time(self) -> float:
        return self.twin.time

    @property
    def done(self) -> bool:
        return self._over or self.twin.done or self.twin.truncated

    @property
    def camera_names(self) -> tuple[str, ...]:
        return self.twin.scene.camera_names

    def advance(self, seconds: float) -> None:
        """Step the episode by ``seconds`` of simulated time (less if it ends), deciding where it must."""
        t0 = _time.perf_counter()
        target = self.twin.time + max(0.0, float(seconds))
        while not self._over:
            try:
                self._stepping.send(target)
                break  # paused at the target
            except StopIteration as stop:
                obs, _, terminated, truncated, info = stop.value
                if terminated or truncated:
                    self._over = True
                    break
                self._stepping = self.env.stepping(int(self.policy.act(obs, info)))
                next(self._stepping)
        self._wall += _time.perf_counter() - t0

    def run(self) -> dict:
        """Run to the end of the episode; returns :meth:`summary`."""
        while not self.done:
            self.advance(60.0)
        return self.summary()

    def status(self) -> dict:
        """The HUD's numbers (``Twin.status``) with the policy's name."""
        return self.twin.status(getattr(self.policy, "name", type(self.policy).__name__))

    def summary(self) -> dict:
        """The ``pace-twin twin run`` JSON: ``Twin.summary`` with the policy, seed and timing."""
        twin = self.twin
        out = {"policy": getattr(self.policy, "name", type(self.policy).__name__), "seed": self.seed,
               **twin.summary()}
        out["wall_time_s"] = self._wall
        out["real_time_factor"] = (twin.time + twin.robot_offset) / self._wall if self._wall > 0 else None
        return out

