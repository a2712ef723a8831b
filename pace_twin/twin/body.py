"""The human's upper body in the twin: a kinematic torso and arm driven by the tracked hand position.

The hand (the mocap body ``human_hand``, whose origin is the tracked hand point, the wrist) follows the
demonstration; the rest of the body is placed around it every step:

- the **trunk** stands at the subject's ``stance`` (a floor point; the subject faces +y) and is pitched
  forward by ``lean`` rad about the hips (:meth:`pace_twin.data.anthropometry.Body.shoulder`): hips at
  ``HIP_HEIGHT_RATIO * stature`` (Drillis, Contini & Bluestein 1964), shoulders (acromia) at ANSUR II's
  acromial height and biacromial breadth;
- the **arm** is two rigid links, upper arm (acromion to radiale, ANSUR II ``acromionradialelength``) and
  forearm (radiale to stylion, ``radialestylionlength``), solved analytically: with ``d`` the shoulder to
  wrist distance, the elbow lies on the circle of points ``upper_arm`` from the shoulder and ``forearm`` from
  the wrist (the law of cosines), and one point of that circle is picked by the **swivel angle**, the
  rotation of the arm's plane about the shoulder-wrist axis (Korein J.U., *A Geometric Investigation of
  Reach*, MIT Press, 1985; the analytic limb solution of Tolani D., Goswami A., Badler N.I., "Real-time
  inverse kinematics techniques for anthropomorphic limbs", *Graphical Models* 62(5):353-388, 2000). The
  rule here is a fixed swivel measured from the lowest elbow position (the elbow hangs as low as the hand
  allows, the "elbow down" posture of natural reaching; Kim H., Miller L.M., Byl N., Abrams G.M., Rosen J.,
  "Redundancy resolution of the human arm and an upper limb exoskeleton", *IEEE Trans. Biomed. Eng.*
  59(6):1770-1779, 2012), turned outwards, away from the trunk, by :data:`DEFAULT_SWIVEL` (20 deg; a choice
  of this project, not a fitted value);
- a target beyond :data:`COMFORT` (90 %) of the reach makes the subject lean further forward (solved in
  closed form, up to :data:`MAX_LEAN`), then step towards it just enough, the hips staying behind the
  assembly table's edge (the demonstrations' hands go farther over the table than a standing arm
  reaches);
- a hand target still out of reach (farther than ``upper_arm + forearm`` or nearer than ``|upper_arm -
  forearm|``) is clamped onto the reachable shell along the shoulder-target line, and counted
  (:attr:`HumanBody.clamped`, the largest miss in :attr:`HumanBody.max_clamp_m`); none of the built-in
  dataset's samples is.

Subjects: a demonstration's ``meta["subject"]`` gives sex, working hand, stature and stance (synthetic data);
the other dimensions are their expectation given stature (:meth:`Body.given_stature`); it does not give
the trunk's resting lean, which is :data:`DEFAULT_LEAN`. Without subject metadata (recorded data) the body
is ANSUR II's mean man, right-handed, at ``workcell.HUMAN_STANCE`` (``HumanBody()``).

Collision geometry (capsules, one mocap body each so that a subject's sizes are set by
:meth:`HumanBody.bind` without recompiling): ``human_torso`` (hips to the shoulder line), ``human_shoulders``
(acromion to acromion), ``human_head`` (a sphere), ``human_upper_arm``, ``human_forearm``, and
``human_hand`` on the existing ``human_hand`` mocap body (wrist to fingertips, ANSUR II hand length). The
radii are approximations of this project (stated at :data:`RADII`), not measurements. The legs are
drawn but do not collide (the robot never reaches under the table). The hand's orientation stays
world-fixed (palm down, fingers towards +y): parts the hand carries are welded in its frame.

The human geoms get the contact bit ``human_bit`` and collide only with ``robot_bit`` (the robot's
geoms): the robot feels the human, while tables, parts, cubes and the body itself never touch it (mocap
bodies are kinematic: a contact pushes only the robot).

    body = HumanBody.for_trajectory(trajectory)   # per replayed demonstration
    body.bind(model)                              # sizes and ids
    body.apply(data, body.pose(target))           # every physics step, before mj_step (numba kernels:
                                                  # about 2 us a pose, 4 us with apply)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from pace_twin.data.anthropometry import Body
from pace_twin.tasks import workcell as wc

__all__ = ["BodyPose", "HumanBody", "add_human_body", "collision_geoms", "SEGMENTS", "RADII", "DEFAULT_SWIVEL",
           "DEFAULT_LEAN", "MAX_LEAN", "COMFORT"]

#: Swivel angle of the arm's plane, outwards from the lowest elbow position, rad (a choice: see the module).
DEFAULT_SWIVEL = math.radians(20.0)
#: The trunk's resting forward lean, rad (demonstrations do not record it: the middle of the synthetic
#: subjects' range, ``GeneratorConfig.lean_range`` = 0.05 to 0.35 rad).
DEFAULT_LEAN = 0.2
#: The farthest the trunk leans forward to bring the hand within reach, rad (60 deg of trunk and hip
#: flexion, reaching across the table; a choice: the synthetic demonstrations reach up to about 55 deg's
#: worth from their subjects' stances, and with 40 deg a fifth of rail placing's samples fell short).
MAX_LEAN = math.radians(60.0)
#: Beyond this fraction of the arm's full reach the subject leans further, then steps (a choice: people
#: lean or step before they lock the elbow).
COMFORT = 0.9
#: Collision radii, m (approximations of an adult's segments, a choice of this project): the trunk about
#: half a chest depth, the upper arm and forearm about their mid circumference / 2 pi, the head half its
#: length, the hand half the palm's width (the visual palm is 8 cm wide).
RADII = {"torso": 0.12, "shoulders": 0.055, "head": 0.10, "upper_arm": 0.05, "forearm": 0.04, "hand": 0.04,
         "legs": 0.11}
#: The body's segments, each a mocap body ``human_<name>`` with one geom ``human_<name>`` (the hand's geom
#: sits on the existing ``human_hand`` body).
SEGMENTS = ("torso", "shoulders", "head", "upper_arm", "forearm", "hand", "legs")
_COLLIDING = ("torso", "shoulders", "head", "upper_arm", "forearm", "hand")
# about x by +90 deg: the capsule's axis along y (a capsule is symmetric; the quaternion MuJoCo compiles
# the hand's ``fromto`` to, so that bind() matches a compiled model)
_ALONG_Y = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)
_jit = functools.partial(njit, cache=True, error_model="numpy")
_SKIN, _CLOTH, _TROUSERS = (0.93, 0.75, 0.62, 1.0), (0.2, 0.3, 0.45, 1.0), (0.2, 0.2, 0.25, 1.0)
_RGBA = {"torso": _CLOTH, "shoulders": _CLOTH, "head": _SKIN, "upper_arm": _CLOTH, "forearm": _CLOTH,
         "hand": (0.93, 0.75, 0.62, 0.0), "legs": _TROUSERS}  # the hand's collision capsule is invisible


class BodyPose(NamedTuple):
    """Where the body is for one hand target; every point (3,) m in the workcell frame.

    ``hip``: the lean's pivot; ``neck``: the middle of the shoulder line; ``head``: the head's centre;
    ``shoulder``, ``elbow``, ``hand``: the working arm (``hand`` is the wrist, the tracked point: the target,
    or the nearest reachable point to it when ``clamped``); ``other_shoulder``: the other acromion;
    ``lean``: the trunk's forward pitch, rad; ``step``: (2,) how far the subject stepped (x, y) from the
    stance, m; ``clamped``: the target was out of reach even so.
    """

    hip: np.ndarray
    neck: np.ndarray
    head: np.ndarray
    shoulder: np.ndarray
    other_shoulder: np.ndarray
    elbow: np.ndarray
    hand: np.ndarray
    lean: float
    step: np.ndarray
    clamped: bool


class HumanBody:
    """One subject's upper body: trunk from stance and lean, a two-link arm solved for the hand.

    Args:
        body: the subject's anthropometry (default: ANSUR II's mean man, right-handed).
        stance: (3,) floor point the subject stands on, m (default ``workcell.HUMAN_STANCE``).
        lean: the trunk's forward pitch about the hips at rest, rad.
        swivel: the arm's swivel angle outwards from the lowest elbow position, rad.
        front: the farthest (largest y) the hips may step to, m (default: a torso's radius behind the
            assembly table's near edge).

    A target farther than :data:`COMFORT` x the arm's reach from the shoulder makes the subject lean
    further forward (up to :data:`MAX_LEAN`), then step towards it, just enough, with the hips behind
    ``front``; a target the arm cannot reach even so is clamped onto its reach.

    Attributes:
        clamped: how many :meth:`pose` calls had a target out of reach (clamped onto the reach).
        max_clamp_m: the largest distance from a target to the point the hand was clamped to, m.
    """

    def __init__(self, body: Body | None = None, stance=None, lean: float = DEFAULT_LEAN,
                 swivel: float = DEFAULT_SWIVEL, front: float | None = None):
        self.body = body if body is not None else Body.given_stature("male")
        stance = np.array(wc.HUMAN_STANCE if stance is None else stance, dtype=float)
        if stance.shape != (3,) or not np.isfinite(stance).all():
            raise ValueError(f"HumanBody: field 'stance' must be 3 finite numbers (m), got {stance!r}")
        for name, value, hi in (("lean", lean, MAX_LEAN), ("swivel", swivel, math.pi / 2)):
            if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and 0 <= value <= hi):
                raise ValueError(f"HumanBody: field {name!r} must be an angle in [0, {hi:.3g}] rad, got {value!r}")
        self.stance, self.lean, self.swivel = stance, float(lean), float(swivel)
        b = self.body
        self.upper_arm, self.forearm = float(b.upper_arm), float(b.forearm)
        self.side = b.side
        self.trunk = b.acromial_height - b.hip_height  # hips to the shoulder line, m
        self.hip = stance + np.array([0.0, 0.0, b.hip_height])
        self.half_breadth = b.shoulder_breadth / 2
        self.head_up = b.stature - b.acromial_height - RADII["head"]  # shoulder line to the head's centre, m
        table = wc.ASSEMBLY_TABLE
        self.front = float(table.centre[1] - table.size[1] / 2 - RADII["torso"]) if front is None else float(front)
        if not math.isfinite(self.front):
            raise ValueError(f"HumanBody: field 'front' must be a finite y in m, got {front!r}")
        self._halves = self.half_lengths()
        hx, hy, hz = self.hip
        self._params = np.array([hx, hy, hz, self.side, self.half_breadth, self.trunk, self.head_up,
                                 self.upper_arm, self.forearm, self.lean, math.cos(self.swivel),
                                 math.sin(self.swivel), self.front, COMFORT * self.reach, MAX_LEAN])
        self._apply = np.array([self._halves["torso"], self._halves["legs"]])
        self.clamped = 0
        self.max_clamp_m = 0.0
        self._ids: dict[str, int] | None = None

    # -- construction ---------------------------------------------------------------------------------
    @classmethod
    def for_subject(cls, subject: Mapping | None, lean: float = DEFAULT_LEAN, swivel: float = DEFAULT_SWIVEL,
                    where: str = "trajectory meta") -> "HumanBody":
        """The body described by a demonstration's ``meta["subject"]`` (``sex``, ``hand`` ``"left"`` or
        ``"right"``, ``stature`` m, ``stance`` (3,) m); None: the default body (``HumanBody()``)."""
        if subject is None:
            return cls(lean=lean, swivel=swivel)
        for key in ("sex", "hand", "stature", "stance"):
            if key not in subject:
                raise ValueError(f"{where}: field 'subject' lacks {key!r} (expected sex, hand, stature, stance)")
        if subject["hand"] not in ("left", "right"):
            raise ValueError(f"{where}: field 'subject.hand' must be 'left' or 'right', got {subject['hand']!r}")
        try:
            body = Body.given_stature(subject["sex"], subject["stature"], left_handed=subject["hand"] == "left")
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: field 'subject': {exc}") from None
        return cls(body, stance=subject["stance"], lean=lean, swivel=swivel)

    @classmethod
    def for_trajectory(cls, trajectory, swivel: float = DEFAULT_SWIVEL) -> "HumanBody":
        """The body of the subject who recorded ``trajectory`` (a :class:`pace_twin.data.Trajectory`):
        :meth:`for_subject` of its ``meta["subject"]`` (the default body without one)."""
        return cls.for_subject(trajectory.meta.get("subject"), swivel=swivel,
                               where=f"trajectory {trajectory.name} meta")

    @property
    def reach(self) -> float:
        """``upper_arm + forearm``, m: the farthest the wrist gets from the shoulder."""
        return self.upper_arm + self.forearm

    @property
    def min_reach(self) -> float:
        """``|upper_arm - forearm|``, m: the nearest the wrist gets to the shoulder (elbow fully bent)."""
        return abs(self.upper_arm - self.forearm)

    def shoulder_at(self, lean: float, step: float = 0.0) -> np.ndarray:
        """(3,) m: the working shoulder with the trunk at ``lean`` rad, stepped ``step`` m along x."""
        hx, hy, hz = self.hip
        return np.array([hx + step + self.side * self.half_breadth, hy + self.trunk * math.sin(lean),
                         hz + self.trunk * math.cos(lean)])

    # -- kinematics -----------------------------------------------------------------------------------
    def pose(self, hand_position) -> BodyPose:
        """The body for the hand (wrist) at ``hand_position`` (3,) m: lean and step as needed, then the
        two-link arm with its elbow by the swivel rule; a target out of reach is clamped and counted."""
        out = np.empty(_OUT)
        _solve(float(hand_position[0]), float(hand_position[1]), float(hand_position[2]), self._params, out)
        miss = out[24]
        if miss > 0.0:
            self.clamped += 1
            self.max_clamp_m = max(self.max_clamp_m, float(miss))
        return BodyPose(out[0:3], out[3:6], out[6:9], out[9:12], out[12:15], out[15:18], out[18:21],
                        float(out[21]), out[22:24], bool(miss > 0.0))

    def segments(self, pose: BodyPose) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``{segment: (p0, p1)}`` (3,) m each: the end points of every segment's capsule axis in ``pose``
        (the head's two points coincide: a sphere)."""
        axis = np.array([0.0, math.sin(pose.lean), math.cos(pose.lean)])
        hand_tip = np.array([0.0, 2.0 * self.half_lengths()["hand"], 0.0])  # fingers towards +y
        return {"torso": (pose.hip, pose.neck - RADII["torso"] * axis),  # its cap ends at the shoulder line
                "shoulders": (pose.other_shoulder, pose.shoulder), "head": (pose.head, pose.head),
                "upper_arm": (pose.shoulder, pose.elbow), "forearm": (pose.elbow, pose.hand),
                "hand": (pose.hand, pose.hand + hand_tip),
                "legs": (pose.hip - np.array([0.0, 0.0, 2.0 * self.half_lengths()["legs"]]), pose.hip)}

    def half_lengths(self) -> dict[str, float]:
        """``{segment: half the length of its capsule's axis}`` m (constant for a subject; no head: a sphere)."""
        return {"torso": (self.trunk - RADII["torso"]) / 2, "shoulders": self.half_breadth,
                "upper_arm": self.upper_arm / 2, "forearm": self.forearm / 2,
                "hand": (self.body.hand_length - RADII["hand"]) / 2,
                "legs": (self.body.hip_height - RADII["legs"]) / 2}

    # -- the scene ------------------------------------------------------------------------------------
    def bind(self, model: mujoco.MjModel) -> "HumanBody":
        """Find the body's mocap bodies and geoms in ``model`` (built with :func:`add_human_body`) and set
        the geoms' sizes (and bounding volumes) to this subject's. Returns self."""
        ids = {}
        halves = self._halves
        for name in SEGMENTS:
            body = "human_hand" if name == "hand" else f"human_{name}"
            try:
                ids[name] = int(model.body(body).mocapid[0])
                geom = model.geom(f"human_{name}").id
            except KeyError:
                raise ValueError(f"HumanBody.bind: the model has no mocap body {body!r} with geom "
                                 f"'human_{name}' (build the scene with add_human_body)") from None
            if name == "head":
                continue
            half = halves[name]
            if name == "hand":  # in the hand's (world-aligned) frame: from the wrist towards +y
                model.geom_pos[geom] = [0.0, half, 0.0]
                model.geom_quat[geom] = _ALONG_Y
            radius = model.geom_size[geom, 0]
            model.geom_size[geom, 1] = half
            model.geom_rbound[geom] = radius + half
            model.geom_aabb[geom, 3:] = [radius, radius, radius + half]
        self._ids = ids
        self._mocap = np.array([ids[name] for name in SEGMENTS], dtype=np.int64)
        return self

    def apply(self, data: mujoco.MjData, pose: BodyPose) -> None:
        """Write ``pose`` into ``data``'s mocap poses: every segment's mocap body at its capsule's middle,
        its z axis along the capsule; the hand at ``pose.hand`` (its orientation unchanged)."""
        if self._ids is None:
            raise RuntimeError("HumanBody.apply: call bind(model) first")
        _write(pose.hip, pose.head, pose.shoulder, pose.other_shoulder, pose.elbow, pose.hand, pose.lean,
               self._apply, self._mocap, data.mocap_pos, data.mocap_quat)


_OUT = 25  # hip, neck, head, shoulder, other shoulder, elbow, hand (3 each), lean, step (2), miss


@_jit
def _solve(tx, ty, tz, p, out):
    """The pose for the hand target (tx, ty, tz) m into ``out`` (25,); ``p`` as ``HumanBody._params``:
    hip (3), side, half breadth, trunk, head offset, upper arm, forearm, rest lean, cos and sin of the
    swivel, front, comfortable reach, maximum lean. ``out[24]``: how far the target was clamped, m (0: not)."""
    hx, hy, hz, side, half_breadth, trunk, head_up = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    a, b, lean, cos_sw, sin_sw, front, comfort, max_lean = p[7], p[8], p[9], p[10], p[11], p[12], p[13], p[14]
    step_x, step_y = 0.0, 0.0
    sx = hx + side * half_breadth
    wx, wy, wz = tx - sx, ty - hy, tz - hz  # the target from the hip, lateral offset taken out
    d2 = wx * wx + (trunk * math.sin(lean) - wy) ** 2 + (trunk * math.cos(lean) - wz) ** 2
    if d2 > comfort * comfort:
        # lean forward: |S(lean) - T| = comfort  <=>  wy sin(lean) + wz cos(lean) = c
        c = (wx * wx + trunk * trunk + wy * wy + wz * wz - comfort * comfort) / (2.0 * trunk)
        rho, phi = math.hypot(wy, wz), math.atan2(wy, wz)
        target_lean = phi - math.acos(max(-1.0, min(1.0, c / rho))) if rho > 0 else max_lean
        lean = min(max(target_lean, lean), max_lean)
        vx, vy, vz = wx, wy - trunk * math.sin(lean), wz - trunk * math.cos(lean)
        if vx * vx + vy * vy + vz * vz > comfort * comfort:
            # step towards the target, just enough (the hips stay behind ``front``)
            h = math.hypot(vx, vy)
            t = h - math.sqrt(max(comfort * comfort - vz * vz, 0.0))
            if h > 0:
                step_x, step_y = t * vx / h, min(t * vy / h, front - hy)
    sin_l, cos_l = math.sin(lean), math.cos(lean)
    sx += step_x
    sy, sz = hy + step_y + trunk * sin_l, hz + trunk * cos_l
    vx, vy, vz = tx - sx, ty - sy, tz - sz
    d = math.sqrt(vx * vx + vy * vy + vz * vz)
    if d < 1e-12:  # on the shoulder: any direction is as good; reach forward
        ux, uy, uz = 0.0, 1.0, 0.0
    else:
        ux, uy, uz = vx / d, vy / d, vz / d
    lo, hi = abs(a - b), a + b
    miss = 0.0
    if d < lo or d > hi:
        reachable = min(max(d, lo), hi)
        miss = abs(d - reachable)
        d = reachable
        tx, ty, tz = sx + d * ux, sy + d * uy, sz + d * uz
    # the elbow circle: centre on the shoulder-wrist axis, radius from the law of cosines
    x = (a * a - b * b + d * d) / (2.0 * d) if d > 0 else 0.0
    r = math.sqrt(max(a * a - x * x, 0.0))
    # towards the lowest point of the circle: -z minus its part along u (straight up or down: back)
    lx, ly, lz = uz * ux, uz * uy, uz * uz - 1.0
    n = math.sqrt(lx * lx + ly * ly + lz * lz)
    if n < 1e-9:
        lx, ly, lz = uy * ux, uy * uy - 1.0, uy * uz
        n = math.sqrt(lx * lx + ly * ly + lz * lz)
    lx, ly, lz = lx / n, ly / n, lz / n
    # away from the trunk, in the circle's plane: side * (low x u)
    ox, oy, oz = side * (ly * uz - lz * uy), side * (lz * ux - lx * uz), side * (lx * uy - ly * ux)
    cs, sn = r * cos_sw, r * sin_sw
    hipx, hipy = hx + step_x, hy + step_y
    neck = (hipx, hipy + trunk * sin_l, hz + trunk * cos_l)
    values = (hipx, hipy, hz, neck[0], neck[1], neck[2], neck[0], neck[1] + head_up * sin_l, neck[2] + head_up * cos_l,
              sx, sy, sz, sx - 2.0 * side * half_breadth, sy, sz,
              sx + x * ux + cs * lx + sn * ox, sy + x * uy + cs * ly + sn * oy, sz + x * uz + cs * lz + sn * oz,
              tx, ty, tz, lean, step_x, step_y, miss)
    for i in range(_OUT):
        out[i] = values[i]


@_jit
def _z_onto(qpos, qquat, k, p0, p1):
    """Mocap ``k`` at the middle of ``p0``-``p1`` with its z axis along it (the shortest rotation)."""
    vx, vy, vz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    n = math.sqrt(vx * vx + vy * vy + vz * vz)
    for i in range(3):
        qpos[k, i] = (p0[i] + p1[i]) / 2
    if n < 1e-12:
        return
    vx, vy, vz = vx / n, vy / n, vz / n
    if vz < -1.0 + 1e-12:  # straight down: half a turn about x
        qquat[k, 0], qquat[k, 1], qquat[k, 2], qquat[k, 3] = 0.0, 1.0, 0.0, 0.0
        return
    w, x, y = 1.0 + vz, -vy, vx  # (1 + z.v, z x v), normalised
    m = math.sqrt(w * w + x * x + y * y)
    qquat[k, 0], qquat[k, 1], qquat[k, 2], qquat[k, 3] = w / m, x / m, y / m, 0.0


@_jit
def _write(hip, head, shoulder, other, elbow, hand, lean, halves, ids, qpos, qquat):
    """Every segment's mocap pose (``ids`` in :data:`SEGMENTS` order; ``halves``: the torso's and legs'
    half lengths, m)."""
    sin_l, cos_l = math.sin(lean), math.cos(lean)
    k = ids[0]  # torso: from the hip along the trunk, its z axis (0, sin, cos): about x by -lean
    for i in range(3):
        qpos[k, i] = hip[i]
    qpos[k, 1] += halves[0] * sin_l
    qpos[k, 2] += halves[0] * cos_l
    qquat[k, 0], qquat[k, 1], qquat[k, 2], qquat[k, 3] = math.cos(lean / 2), -math.sin(lean / 2), 0.0, 0.0
    _z_onto(qpos, qquat, ids[1], other, shoulder)
    for i in range(3):
        qpos[ids[2], i] = head[i]
        qpos[ids[5], i] = hand[i]
        qpos[ids[6], i] = hip[i]
    qpos[ids[6], 2] -= halves[1]
    _z_onto(qpos, qquat, ids[3], shoulder, elbow)
    _z_onto(qpos, qquat, ids[4], elbow, hand)


def _z_to(vec: np.ndarray) -> np.ndarray:
    """(4,) the quaternion turning the z axis onto ``vec`` (3,)."""
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, np.asarray(vec, dtype=float))
    return quat


def add_human_body(spec: mujoco.MjSpec, *, robot_bit: int, human_bit: int, body: HumanBody | None = None) -> HumanBody:
    """Add the body's mocap bodies and geoms to ``spec``, which must have the mocap body ``human_hand``;
    sized and posed as ``body`` (default ``HumanBody()``) with the hand where ``human_hand`` is.

    Colliding geoms get ``contype = human_bit`` and ``conaffinity = robot_bit``: they touch only geoms whose
    ``contype`` has ``robot_bit`` (the robot's). Returns the body used (bind it to the compiled model).
    """
    body = body if body is not None else HumanBody()
    hand_body = spec.body("human_hand")
    if hand_body is None or not hand_body.mocap:
        raise ValueError("add_human_body: the spec needs the mocap body 'human_hand'")
    pose = body.pose(np.asarray(hand_body.pos, dtype=float))
    body.clamped, body.max_clamp_m = 0, 0.0
    for name, (p0, p1) in body.segments(pose).items():
        if name == "hand":
            holder = hand_body
            length = body.body.hand_length - RADII["hand"]
            geom = holder.add_geom(name="human_hand", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                                   fromto=[0.0, 0.0, 0.0, 0.0, length, 0.0], size=[RADII["hand"], 0, 0])
        else:
            holder = spec.worldbody.add_body(name=f"human_{name}", mocap=True, pos=list((p0 + p1) / 2),
                                             quat=list(_z_to(p1 - p0)) if name != "head" else [1, 0, 0, 0])
            if name == "head":
                geom = holder.add_geom(name="human_head", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[RADII["head"], 0, 0])
            else:
                geom = holder.add_geom(name=f"human_{name}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                                       size=[RADII[name], body.half_lengths()[name], 0])
        geom.rgba = list(_RGBA[name])
        geom.mass = 0.0
        if name in _COLLIDING:
            geom.contype, geom.conaffinity = int(human_bit), int(robot_bit)
        else:
            geom.contype = geom.conaffinity = 0
            geom.group = 2
    return body


def collision_geoms(model: mujoco.MjModel) -> list[int]:
    """The ids of the body's colliding geoms in ``model`` (torso, shoulders, head, upper arm, forearm,
    hand): the human side of a separation monitor."""
    try:
        return [int(model.geom(f"human_{name}").id) for name in _COLLIDING]
    except KeyError:
        raise ValueError("collision_geoms: the model has no human body (build the scene with add_human_body)") from None
