"""Robot motion: mink inverse kinematics to Cartesian TCP goals, ruckig jerk-limited joint trajectories.

``InverseKinematics`` turns a TCP goal (position (3,) m and orientation) into a joint goal (7,) rad by
iterating mink's differential IK (a frame task on the TCP, a posture task towards the home pose,
configuration limits and collision avoidance between the arm and the workcell's tables) until the goal is
met; a goal it cannot meet raises ``UnreachableGoalError`` after a bounded number of iterations.

``plan`` times a joint path through waypoints with ruckig: each segment is a time-optimal, jerk-limited,
straight-in-joint-space rest-to-rest motion within the Panda's velocity, acceleration and jerk limits, scaled the way MoveIt scales them on the real cell. The result is a
``JointTrajectory`` with ``duration``, ``sample(t)`` and ``sample_grid(times)``.

Measured with ``benchmarks/robot_motion_speed.py`` (numbers in ``benchmarks/RESULTS.md``): a typical
reach (home to 12 cm above the cube tray) takes 0.73 s at full limits and 1.93 s at the default scaling
(0.27); the motions of one cube-sorting move (home, above a slot, the slot, above it, above a bin, home)
take 3.1 s and 8.0 s.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import mink
import mujoco
import numpy as np
import qpsolvers
from ruckig import InputParameter, Result, Ruckig, Trajectory

from pace_twin.tasks.workcell import PEDESTAL, ROBOT_BASE, TABLES, Box
from pace_twin.twin._panda_facts import SHOULDER_TO_TCP_MAX
from pace_twin.twin.robot import HOME_Q, PANDA_LIMITS, JointLimits, RobotModel, attach_panda

__all__ = [
    "DEFAULT_VELOCITY_SCALING",
    "DEFAULT_ACCELERATION_SCALING",
    "UnreachableGoalError",
    "IKResult",
    "InverseKinematics",
    "JointTrajectory",
    "plan",
    "top_down_rotation",
]

#: Default velocity and acceleration scaling of the planner (fractions of the datasheet limits), chosen
#: so that one cube-sorting move of the twin lasts about 8 s, as on the real cell (the twin's sorting skill
#: of ``pace_twin.twin.skills``, averaged over its 9 tray slots x 4 bins, gripper time included: 7.97 s).
DEFAULT_VELOCITY_SCALING = 0.27
DEFAULT_ACCELERATION_SCALING = 0.27


class UnreachableGoalError(ValueError):
    """The IK could not bring the TCP to the goal; ``position_error`` (m) and ``orientation_error``
    (rad) are the smallest residuals reached (for a goal beyond the arm's reach, found without
    iterating: its distance beyond it, and NaN), ``iterations`` the IK iterations spent in all attempts."""

    def __init__(self, message: str, position_error: float, orientation_error: float, iterations: int) -> None:
        super().__init__(message)
        self.position_error = position_error
        self.orientation_error = orientation_error
        self.iterations = iterations


def top_down_rotation(yaw: float = 0.0) -> np.ndarray:
    """(3, 3) rotation of a TCP pointing straight down (z axis along -z of the world) whose x axis makes
    angle ``yaw`` (rad) with the world x axis; the fingers close along the TCP y axis. ``yaw = 0`` is
    the TCP orientation at the home pose."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def _as_rotation(orientation: np.ndarray, what: str) -> np.ndarray:
    o = np.asarray(orientation, dtype=float)
    if o.shape == (4,):
        n = np.linalg.norm(o)
        if not np.isfinite(n) or n < 1e-9:
            raise ValueError(f"{what}: quaternion (w, x, y, z) must be finite and non-zero, got {o}")
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, o / n)
        return mat.reshape(3, 3)
    if o.shape == (3, 3) and np.all(np.isfinite(o)):
        if not np.allclose(o @ o.T, np.eye(3), atol=1e-6) or np.linalg.det(o) < 0:
            raise ValueError(f"{what}: a (3, 3) rotation matrix must be orthonormal with determinant +1")
        return o
    raise ValueError(f"{what}: expected a quaternion (4,) (w, x, y, z) or a rotation matrix (3, 3), got shape {o.shape}")


def _rotation_angle(r: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)))


@dataclass(frozen=True)
class IKResult:
    """A joint goal ``q`` (7,) rad, its TCP residuals (m, rad) and the iterations it took."""

    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int


def _pick_solver(solver: str | None) -> str:
    available = qpsolvers.available_solvers
    if solver is not None:
        if solver not in available:
            raise ValueError(f"IK solver: {solver!r} is not installed; qpsolvers sees {available}")
        return solver
    for name in ("daqp", "quadprog", "osqp", "proxqp", "clarabel"):
        if name in available:
            return name
    raise ValueError(f"IK solver: no QP solver installed (qpsolvers sees {available}); install daqp")


class InverseKinematics:
    """Iterated mink IK for the Panda's TCP in the workcell frame.

    The IK runs on its own small model: the Panda (default: the project's; any Panda MJCF by ``robot_xml``)
    with its base at ``base`` and the ``obstacles`` as static boxes, so it does not depend on the scene's
    other bodies. The arm's links 2..7, hand and fingers keep ``min_clearance`` metres from every obstacle
    (a mink collision-avoidance limit); solutions where the wrist or hand come that close to the links
    near the base are rejected.

    Args:
        robot_xml: a Panda MJCF (None: the project's ``assets/panda/panda.xml``).
        obstacles: boxes the arm must not touch (default: the three tables and the pedestal).
        base: position of the robot base (link0) in the workcell, m.
        posture: joint configuration (7,) the redundancy is pulled towards (default: home).
        position_tolerance: goal tolerance on the TCP position, m.
        orientation_tolerance: goal tolerance on the TCP orientation, rad.
        max_iterations: iterations per attempt (an attempt also stops after 20 iterations without progress).
        restarts: extra attempts from random joint configurations (drawn from ``seed``, the same for every
            call) after the attempts from ``q_init`` and from the posture; a goal none of them meets
            raises ``UnreachableGoalError``.
        min_clearance: smallest allowed distance between the arm and an obstacle, m.
        solver: the QP solver name for qpsolvers (None: daqp, quadprog, ... whichever is installed).
    """

    def __init__(
        self,
        robot_xml: str | os.PathLike | None = None,
        *,
        obstacles: Sequence[Box] = (*TABLES, PEDESTAL),
        base: Sequence[float] = tuple(ROBOT_BASE),
        posture: np.ndarray = HOME_Q,
        position_tolerance: float = 2e-4,
        orientation_tolerance: float = 2e-3,
        max_iterations: int = 200,
        restarts: int = 6,
        seed: int = 0,
        min_clearance: float = 0.005,
        solver: str | None = None,
    ) -> None:
        if position_tolerance <= 0 or orientation_tolerance <= 0:
            raise ValueError("IK tolerances: position_tolerance and orientation_tolerance must be > 0")
        if max_iterations < 1:
            raise ValueError(f"IK max_iterations: expected >= 1, got {max_iterations}")
        self.solver = _pick_solver(solver)
        spec = mujoco.MjSpec()
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        attach_panda(spec, prefix="panda/", pos=base, robot_xml=robot_xml)
        obstacle_names = []
        for box in obstacles:
            name = f"obstacle/{box.name}"
            spec.worldbody.add_geom(
                name=name,
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=list(map(float, box.centre)),
                size=list(map(float, box.half_size)),
            )
            obstacle_names.append(name)
        self.model = spec.compile()
        self.robot = RobotModel(self.model, prefix="panda/")
        self.position_tolerance = float(position_tolerance)
        self.orientation_tolerance = float(orientation_tolerance)
        self.max_iterations = int(max_iterations)
        if restarts < 0:
            raise ValueError(f"IK restarts: expected >= 0, got {restarts}")
        self.restarts = int(restarts)
        self.seed = int(seed)
        lo, hi = self.robot.limits.q_min, self.robot.limits.q_max
        rng = np.random.default_rng(self.seed)
        self._restart_qs = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), size=(self.restarts, 7))
        self._posture_q = self.robot._check_q(posture, "IK posture")

        m = self.model
        self.configuration = mink.Configuration(m)
        self.configuration.update(self._full_q(self._posture_q))
        # the shoulder (joint-2 axis origin = link2's origin) does not move with any joint but joint 1's axis
        self._shoulder = self.configuration.data.xpos[self.robot.body_ids[2]].copy()
        frame_name, frame_type = self.robot.tcp_frame
        self._frame_task = mink.FrameTask(frame_name, frame_type, position_cost=1.0, orientation_cost=0.5, lm_damping=1e-2)
        self._posture_coarse = mink.PostureTask(m, cost=1e-2)
        self._posture_fine = mink.PostureTask(m, cost=1e-5)
        q_posture = self._full_q(self._posture_q)
        self._posture_coarse.set_target(q_posture)
        self._posture_fine.set_target(q_posture)
        self._limits: list[mink.Limit] = [mink.ConfigurationLimit(m, min_distance_from_limits=1e-3)]
        self.min_clearance = float(min_clearance)
        bodies = self.robot.body_ids  # link0 .. link7, hand, fingers (depth-first order)

        def collision_geoms(body_ids) -> list[int]:
            return [g for g in range(m.ngeom) if m.geom_bodyid[g] in body_ids and (m.geom_contype[g] or m.geom_conaffinity[g])]

        # Self-collision is checked on solutions only (a start or result that fails is dropped): the wrist,
        # hand and fingers against link0..3, the forearm against link0..1.
        self._pairs: list[tuple[int, int]] = [
            (a, b) for a in collision_geoms(bodies[6:]) for b in collision_geoms(bodies[:4])
        ] + [(a, b) for a in collision_geoms(bodies[5:6]) for b in collision_geoms(bodies[:2])]
        if obstacle_names:
            # Links near the base (link0, link1) always sit just above the pedestal: leave them out.
            arm_geoms = collision_geoms(bodies[2:])
            self._pairs += [(g, m.geom(name).id) for g in arm_geoms for name in obstacle_names]
            self._limits.append(
                mink.CollisionAvoidanceLimit(
                    m,
                    geom_pairs=[(arm_geoms, obstacle_names)],
                    minimum_distance_from_collisions=float(min_clearance),
                    collision_detection_distance=float(min_clearance) + 0.05,
                )
            )

    def _full_q(self, q_arm: np.ndarray) -> np.ndarray:
        q = self.model.qpos0.copy()
        q[self.robot.qpos_adr] = q_arm
        if self.robot.has_gripper:
            q[self.model.jnt_qposadr[self.robot.finger_ids]] = 0.02
        return q

    def clearance(self, q: np.ndarray) -> float:
        """Smallest distance (m) at joint positions ``q`` (7,) between the arm (links 2..7, hand, fingers)
        and the obstacles, and between the wrist, hand and fingers and the links near the base; negative
        when they overlap."""
        self.configuration.update(self._full_q(self.robot._check_q(q, "q")))
        return self._clearance()

    def _clearance(self) -> float:
        m, d = self.model, self.configuration.data
        fromto = np.zeros(6)
        out = np.inf
        for g1, g2 in self._pairs:
            out = min(out, mujoco.mj_geomDistance(m, d, g1, g2, 1.0, fromto))
        return float(out)

    def tcp_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) m and rotation (3, 3) in the workcell frame at joint positions ``q`` (7,)."""
        self.configuration.update(self._full_q(self.robot._check_q(q, "q")))
        return self.robot.tcp_pose(self.configuration.data)

    def solve(self, position: np.ndarray, orientation: np.ndarray, q_init: np.ndarray | None = None) -> IKResult:
        """Joint positions putting the TCP at ``position`` (3,) m with ``orientation`` (quaternion (4,)
        w, x, y, z, or rotation matrix (3, 3)), both in the workcell frame.

        Starts from ``q_init`` (7,) (default: the posture), then, if that fails, from the posture, then
        from ``restarts`` random configurations. Raises ``UnreachableGoalError`` (a ValueError) naming
        the goal and the residuals when no attempt meets the tolerances; ValueError for malformed input.
        """
        p_goal = np.asarray(position, dtype=float)
        if p_goal.shape != (3,) or not np.all(np.isfinite(p_goal)):
            raise ValueError(f"IK position: expected 3 finite coordinates (m), got {np.asarray(position)!r}")
        r_goal = _as_rotation(orientation, "IK orientation")
        reach = float(np.linalg.norm(p_goal - self._shoulder))
        if reach > SHOULDER_TO_TCP_MAX:
            raise UnreachableGoalError(
                f"IK: TCP goal position {np.round(p_goal, 4).tolist()} m is unreachable: {reach:.3f} m from the "
                f"shoulder, beyond the arm's {SHOULDER_TO_TCP_MAX:.3f} m",
                reach - SHOULDER_TO_TCP_MAX,
                np.nan,
                0,
            )
        # The frame mink drives: the TCP site, or the hand body TCP offset back along its z axis.
        p_frame = p_goal - r_goal @ self.robot.tcp_local_offset
        target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(r_goal), p_frame)
        self._frame_task.set_target(target)

        starts = [self._posture_q]
        if q_init is not None:
            q_init = self.robot._check_q(q_init, "IK q_init")
            if not np.allclose(q_init, self._posture_q):
                starts.insert(0, q_init)
        starts += list(self._restart_qs)
        lo, hi = self.robot.limits.q_min, self.robot.limits.q_max
        best: tuple[float, float] = (np.inf, np.inf)
        colliding = np.inf  # clearance of the best goal-meeting configuration that hit an obstacle
        total = 0
        for q0 in starts:
            q0 = np.clip(q0, lo, hi)
            self.configuration.update(self._full_q(q0))
            if self._clearance() < self.min_clearance:
                continue  # a start inside an obstacle cannot be steered out of it reliably
            result = self._attempt(q0, p_goal, r_goal)
            total += result.iterations
            met = result.position_error <= self.position_tolerance and result.orientation_error <= self.orientation_tolerance
            if met:
                clearance = self._clearance()
                if clearance >= self.min_clearance - 1e-3:
                    return IKResult(result.q, result.position_error, result.orientation_error, total)
                colliding = min(colliding, clearance)
                continue
            if result.position_error + 0.1 * result.orientation_error < best[0] + 0.1 * best[1]:
                best = (result.position_error, result.orientation_error)
        why = (
            f"reaching it leaves the arm {colliding * 1000:.1f} mm from an obstacle or its own base links "
            f"(negative: overlapping; minimum clearance {self.min_clearance * 1000:.1f} mm); "
            if np.isfinite(colliding)
            else ""
        )
        residual = (
            f"best collision-free residual {best[0] * 1000:.1f} mm, {np.degrees(best[1]):.2f} deg"
            if np.isfinite(best[0])
            else "no collision-free attempt"
        )
        raise UnreachableGoalError(
            f"IK: TCP goal position {np.round(p_goal, 4).tolist()} m, orientation (matrix) "
            f"{np.round(r_goal, 3).tolist()} is unreachable: {why}{residual} after {total} iterations "
            f"(tolerance {self.position_tolerance * 1000:.1f} mm, {np.degrees(self.orientation_tolerance):.2f} deg)",
            best[0],
            best[1],
            total,
        )

    def _residual(self, p_goal: np.ndarray, r_goal: np.ndarray) -> tuple[float, float]:
        p, r = self.robot.tcp_pose(self.configuration.data)
        return float(np.linalg.norm(p - p_goal)), _rotation_angle(r_goal.T @ r)

    def _attempt(self, q0: np.ndarray, p_goal: np.ndarray, r_goal: np.ndarray) -> IKResult:
        cfg = self.configuration
        cfg.update(self._full_q(q0))
        dt = 1.0  # the tasks ask for their whole error per step (gain 1); dt only scales velocities
        best_err, stall = np.inf, 0
        pos_err, ori_err = self._residual(p_goal, r_goal)
        it = 0
        for it in range(1, self.max_iterations + 1):
            if pos_err <= self.position_tolerance and ori_err <= self.orientation_tolerance:
                return IKResult(cfg.q[self.robot.qpos_adr].copy(), pos_err, ori_err, it - 1)
            # Far from the goal the posture keeps the arm in a familiar shape; close to it, a much
            # weaker posture pull lets the frame task meet the goal (a soft posture biases the solution).
            posture = self._posture_coarse if pos_err > 0.02 or ori_err > 0.2 else self._posture_fine
            try:
                velocity = mink.solve_ik(cfg, [self._frame_task, posture], dt, self.solver, damping=1e-6, limits=self._limits)
            except mink.NoSolutionFound:
                break  # the start violates a limit (e.g. touches an obstacle): give up on this attempt
            cfg.integrate_inplace(velocity, dt)
            pos_err, ori_err = self._residual(p_goal, r_goal)
            err = pos_err + 0.1 * ori_err
            if err < best_err - 1e-6:
                best_err, stall = err, 0
            else:
                stall += 1
                if stall >= 20:  # no progress for 20 iterations: the goal is out of reach from here
                    break
        return IKResult(cfg.q[self.robot.qpos_adr].copy(), pos_err, ori_err, it)


# --- trajectory timing -------------------------------------------------------------------------------


class JointTrajectory:
    """A joint trajectory through waypoints: straight joint-space segments, rest to rest, each timed by a
    one-dimensional ruckig profile of its path parameter.

    Attributes:
        waypoints: (k, 7) joint positions it passes through (at rest), rad.
        times: (k,) times at which it reaches them, s (``times[0] = 0``, ``times[-1] = duration``).
        velocity_scaling, acceleration_scaling: the factors it was planned with.
    """

    def __init__(self, waypoints: np.ndarray, segments: list[Trajectory], velocity_scaling: float, acceleration_scaling: float):
        self.waypoints = waypoints
        self._segments = segments  # segment i moves the path parameter s from 0 to 1 between waypoints i, i+1
        self.times = np.concatenate([[0.0], np.cumsum([seg.duration for seg in segments])])
        self.velocity_scaling = velocity_scaling
        self.acceleration_scaling = acceleration_scaling
        # The 7 cubic pieces of every segment's profile of s (then s = 1 held until the next segment), for
        # vectorised sampling: piece start times (P,), segment index (P,), and s, s', s'', s''' at the start.
        starts, index, p, v, a, j = [], [], [], [], [], []
        for i, (seg, t0) in enumerate(zip(segments, self.times[:-1])):
            pr = seg.profiles[0][0]
            if pr.brake.duration or pr.accel.duration:
                raise RuntimeError("ruckig returned a braking profile for a rest-to-rest segment")
            starts.append(t0 + np.concatenate([[0.0], np.cumsum(pr.t)]))
            index.append(np.full(8, i))
            p.append(pr.p)
            v.append(pr.v)
            a.append(pr.a)
            j.append([*pr.j, 0.0])
        self._t, self._p, self._v, self._a, self._j = (
            np.concatenate(x) if x else np.zeros(0) for x in (starts, p, v, a, j)
        )
        self._seg = np.concatenate(index).astype(int) if index else np.zeros(0, dtype=int)

    @property
    def duration(self) -> float:
        """Total duration, s."""
        return float(self.times[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (7,) rad, velocity (7,) rad/s and acceleration (7,) rad/s^2 at time ``t`` s (held at
        the end points outside [0, duration])."""
        q, qd, qdd = self.sample_grid(np.array([float(t)]))
        return q[0], qd[0], qdd[0]

    def sample_grid(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations (n, 7) at ``times`` (n,) s, vectorised."""
        times = np.asarray(times, dtype=float).reshape(-1)
        n = times.shape[0]
        if not self._segments:
            return np.tile(self.waypoints[0], (n, 1)), np.zeros((n, 7)), np.zeros((n, 7))
        tc = np.clip(times, 0.0, self.duration)
        k = np.clip(np.searchsorted(self._t, tc, side="right") - 1, 0, len(self._t) - 1)
        dt = tc - self._t[k]
        s = self._p[k] + dt * (self._v[k] + dt * (self._a[k] / 2 + dt * self._j[k] / 6))
        sd = self._v[k] + dt * (self._a[k] + dt * self._j[k] / 2)
        sdd = self._a[k] + dt * self._j[k]
        seg = self._seg[k]
        start, delta = self.waypoints[seg], self.waypoints[seg + 1] - self.waypoints[seg]
        q = start + s[:, None] * delta
        qd = sd[:, None] * delta
        qdd = sdd[:, None] * delta
        end = times >= self.duration
        q[end] = self.waypoints[-1]
        qd[end | (times < 0)] = 0.0
        qdd[end | (times < 0)] = 0.0
        return q, qd, qdd


def _check_scaling(value: float, what: str) -> float:
    value = float(value)
    if not 0.0 < value <= 1.0:
        raise ValueError(f"plan {what}: expected a factor in (0, 1], got {value}")
    return value


def plan(
    waypoints: np.ndarray,
    *,
    velocity_scaling: float = DEFAULT_VELOCITY_SCALING,
    acceleration_scaling: float = DEFAULT_ACCELERATION_SCALING,
    limits: JointLimits = PANDA_LIMITS,
) -> JointTrajectory:
    """Time a joint path through ``waypoints`` (k, 7) rad (the first is the start) with ruckig.

    Each segment moves every joint along the straight joint-space line between two waypoints (insert
    waypoints where that line would collide: lift, move above, descend), rest to rest, time-optimally
    within ``velocity_scaling`` x the velocity limits and ``acceleration_scaling`` x the acceleration
    and jerk limits: ruckig times the segment's path parameter s in [0, 1] under the limits of the
    most constrained joint (the idea of ruckig's phase synchronisation, which for some inputs falls
    back to curved paths).

    Raises ValueError when a waypoint is malformed or outside the joint limits or a factor is not in
    (0, 1].
    """
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim == 1:
        wp = wp[None]
    if wp.ndim != 2 or wp.shape[1] != 7 or wp.shape[0] < 1 or not np.all(np.isfinite(wp)):
        raise ValueError(f"plan waypoints: expected a finite (k, 7) array of joint positions (rad), got shape {wp.shape}")
    tol = 1e-6
    outside = np.argwhere((wp < limits.q_min - tol) | (wp > limits.q_max + tol))
    if outside.size:
        i, jnt = outside[0]
        raise ValueError(
            f"plan waypoints[{i}]: joint{jnt + 1} = {wp[i, jnt]:.4f} rad is outside its range "
            f"[{limits.q_min[jnt]:.4f}, {limits.q_max[jnt]:.4f}]"
        )
    vs = _check_scaling(velocity_scaling, "velocity_scaling")
    acs = _check_scaling(acceleration_scaling, "acceleration_scaling")
    v_max, a_max, j_max = limits.velocity * vs, limits.acceleration * acs, limits.jerk * acs
    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    kept, segments = [wp[0]], []
    for a, b in zip(wp[:-1], wp[1:]):
        delta = np.abs(b - a)
        if delta.max() < 1e-9:
            continue
        moving = delta > 0
        inp.max_velocity = [float(np.min(v_max[moving] / delta[moving]))]
        inp.max_acceleration = [float(np.min(a_max[moving] / delta[moving]))]
        inp.max_jerk = [float(np.min(j_max[moving] / delta[moving]))]
        seg = Trajectory(1)
        result = otg.calculate(inp, seg)
        if result not in (Result.Working, Result.Finished):
            raise ValueError(f"plan: ruckig could not time the segment {a.round(4).tolist()} -> {b.round(4).tolist()} ({result})")
        kept.append(b)
        segments.append(seg)
    return JointTrajectory(np.array(kept), segments, vs, acs)
