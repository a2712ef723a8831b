"""Composition of the workcell scene with MjSpec: floor, tables, pedestal, button, cubes, bins, chair, human.

Nothing here is a hand-edited monolithic XML: every element is added by code, every placement comes from
``pace_twin.tasks.workcell``, the chair parts come from the generated fragment
``assets/ivar_chair/chair.xml`` (``make_chair.py``), and the Panda from ``pace_twin.twin.robot``.

Contacts are filtered by bit masks so that physics only computes what matters: cubes touch the tables,
bins, each other and the robot; chair parts touch only the robot (so a grasp can feel them); the human's
body (mocap capsules, :mod:`pace_twin.twin.body`) touches only the robot; everything else is held by weld
equality constraints, which is also how the magnet seats work:

- ``{part}_rest``: the part lies where it is (weld to the world; active at the start),
- ``{part}_robot``: held by the gripper (weld to the Panda's hand), engaged only once both finger pads
  press on the part (:mod:`pace_twin.twin.skills`),
- ``{part}_human``: held by the human hand (weld to the mocap hand),
- ``{part}_seat``: snapped into its magnet seat (weld to the seat's body at the seated pose).

Cubes have no weld at all: the gripper holds them by contact and friction alone (the Panda's finger pads:
``condim`` 4, friction 1.5, priority over the cube's geom, :mod:`pace_twin.twin.robot`; the cube's own
friction 1.0 acts on the tables and bins). There are ``CUBES_PER_COLOUR`` cubes of each colour: eight
lie in the tray, the others wait in the feeder's magazine under the sorting table (``MAGAZINE``), from
where the feeder drops one into a free tray slot when the robot has taken a cube
(:class:`pace_twin.twin.robot_side.Feeder`). :class:`Scene` keeps the ids and the activation helpers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import mujoco
import numpy as np

from pace_twin.assets import asset_path
from pace_twin.tasks import workcell as wc
from pace_twin.twin.body import add_human_body
from pace_twin.twin.sensor import add_hand_sensor

if TYPE_CHECKING:
    from pace_twin.twin.robot import RobotModel

__all__ = [
    "ROBOT_PREFIX",
    "CAMERAS",
    "CUBES_PER_COLOUR",
    "TRAY_SLOTS",
    "TRAY_CUBES",
    "MAGAZINE",
    "FEEDER_DROP",
    "CHAIR_PARTS",
    "TIMESTEP",
    "build_spec",
    "build_scene",
    "Scene",
    "look_at_quat",
    "weld_relpose",
]

TIMESTEP = 0.002  # physics step, s
CAMERAS = ("overview", "shoulder", "assembly")
CUBES_PER_COLOUR = 4
#: Cubes in the tray at the start (one of the nine slots stays free).
TRAY_CUBES = 8
#: Tray slots (9, 3): a 3 x 3 grid spanning the cube spawn square; the cubes take 8, one stays free.
TRAY_SLOTS = np.array(
    [[wc.CUBE_SPAWN_CENTRE[0] + dx, wc.CUBE_SPAWN_CENTRE[1] + dy, wc.CUBE_SPAWN_CENTRE[2]]
     for dx in (-wc.CUBE_SPAWN_HALF_EXTENT, 0.0, wc.CUBE_SPAWN_HALF_EXTENT)
     for dy in (-wc.CUBE_SPAWN_HALF_EXTENT, 0.0, wc.CUBE_SPAWN_HALF_EXTENT)]
)
#: (CUBES_PER_COLOUR * 4 - TRAY_CUBES, 3) where the feeder's magazine keeps its cubes: on the floor under the
#: sorting table, out of the robot's way, m.
MAGAZINE = np.array([[wc.SORTING_TABLE.centre[0], -0.35 + 0.1 * k, wc.CUBE_SIZE / 2]
                     for k in range(CUBES_PER_COLOUR * len(wc.CUBE_COLOURS) - TRAY_CUBES)])
#: Height above its slot from which the feeder drops a cube into the tray, m.
FEEDER_DROP = 0.03
CHAIR_PARTS = ("left_side", "rail_0", "rail_1", "rail_2", "rail_3", "screw_0", "screw_1", "screw_2",
               "allen_key_0", "allen_key_1")
ATTACHMENTS = ("rest", "robot", "human", "seat")

#: Name prefix of the Panda's elements in the scene.
ROBOT_PREFIX = "panda/"
# contact bits: cubes touch the world, the robot and each other; chair parts touch only the fingers; the
# human's body touches only the robot
_WORLD, _ROBOT, _CUBE, _CHAIR, _FINGER, _HUMAN = 1, 2, 4, 8, 16, 32
_HAND_RGBA = (0.93, 0.75, 0.62, 1.0)
_QUAT_Z_TO_Y = (np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0)  # rotation about x by -90 deg: local z -> world y
_QUAT_Z_TO_X = (np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0)  # rotation about y by +90 deg: local z -> world x


def look_at_quat(pos, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Quaternion (4,) of a camera at ``pos`` looking at ``target`` (a MuJoCo camera looks along -z)."""
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, forward)
    mat = np.column_stack([right, cam_up, -forward])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat.flatten())
    return quat


def weld_relpose(data: mujoco.MjData, body1: int, body2: int) -> np.ndarray:
    """(7,) pose of ``body2`` in ``body1``'s frame (pos, quat): the ``relpose`` of a weld keeping them as now."""
    q1_inv = np.zeros(4)
    mujoco.mju_negQuat(q1_inv, data.xquat[body1])
    rel = np.zeros(7)
    mujoco.mju_rotVecQuat(rel[:3], data.xpos[body2] - data.xpos[body1], q1_inv)
    mujoco.mju_mulQuat(rel[3:], q1_inv, data.xquat[body2])
    return rel


def _box(body, name, centre, size, rgba, *, contype=_WORLD, conaffinity=_CUBE, material=None):
    geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(centre),
                         size=list(np.asarray(size, float) / 2), rgba=list(rgba))
    geom.contype, geom.conaffinity = contype, conaffinity
    if material:
        geom.material = material
    return geom


def _visual(geom):
    geom.contype = geom.conaffinity = 0
    geom.mass = 0.0
    geom.group = 2
    return geom


def _add_statics(spec: mujoco.MjSpec) -> None:
    world = spec.worldbody
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.32, 0.34, 0.36], rgb2=[0.28, 0.30, 0.32], width=64, height=64)
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[8, 8], reflectance=0.0)
    floor = world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.05], material="floor")
    floor.contype, floor.conaffinity = _WORLD, _CUBE
    colours = {"sorting_table": (0.55, 0.55, 0.58, 1), "warehouse_table": (0.50, 0.44, 0.36, 1),
               "assembly_table": (0.62, 0.58, 0.52, 1), "pedestal": (0.25, 0.25, 0.28, 1)}
    for box in (*wc.TABLES, wc.PEDESTAL):
        _box(world, box.name, box.centre, box.size, colours[box.name])
    # the explicit-assistance button: a dark base and a red cap (BUTTON is the centre of the cap)
    button = world.add_body(name="button", pos=list(wc.BUTTON))
    for name, pos, size, rgba in (("button_base", (0, 0, -0.012), (0.035, 0.008), (0.15, 0.15, 0.15, 1)),
                                  ("button_cap", (0, 0, 0.0), (0.022, 0.006), (0.85, 0.1, 0.1, 1))):
        _visual(button.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=list(pos), size=list(size),
                                rgba=list(rgba)))
    button.add_site(name="button", size=[0.01, 0.01, 0.01])
    # tray outline on the sorting table
    tray = world.add_body(name="tray", pos=[wc.CUBE_SPAWN_CENTRE[0], wc.CUBE_SPAWN_CENTRE[1], wc.TABLE_HEIGHT])
    half = wc.CUBE_SPAWN_HALF_EXTENT + 0.05
    _visual(tray.add_geom(name="tray", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0, 0, 0.001],
                          size=[half, half, 0.001], rgba=[0.35, 0.35, 0.40, 1]))
    # one open bin per colour: floor + 4 walls; BINS gives the centre of the floor
    wall = 0.006
    sx, sy, sz = wc.BIN_SIZE
    for colour, centre in wc.BINS.items():
        bin_rgba = tuple(0.55 + 0.45 * c for c in wc.CUBE_RGBA[colour][:3]) + (1.0,)
        body = world.add_body(name=f"bin_{colour}", pos=list(centre))
        _box(body, f"bin_{colour}_floor", (0, 0, wall / 2), (sx, sy, wall), bin_rgba)
        for k, (c, s) in enumerate((((sx / 2 - wall / 2, 0, sz / 2), (wall, sy, sz)),
                                    ((-sx / 2 + wall / 2, 0, sz / 2), (wall, sy, sz)),
                                    ((0, sy / 2 - wall / 2, sz / 2), (sx, wall, sz)),
                                    ((0, -sy / 2 + wall / 2, sz / 2), (sx, wall, sz)))):
            _box(body, f"bin_{colour}_wall{k}", c, s, bin_rgba)


def _add_cubes(spec: mujoco.MjSpec) -> list[tuple[str, str]]:
    cubes = []
    i = 0
    for k in range(CUBES_PER_COLOUR):
        for colour in wc.CUBE_COLOURS:
            name = f"cube_{i}"
            start = TRAY_SLOTS[i] if i < TRAY_CUBES else MAGAZINE[i - TRAY_CUBES]
            body = spec.worldbody.add_body(name=name, pos=list(start))
            body.add_freejoint(name=f"{name}_free")
            geom = _box(body, name, (0, 0, 0), (wc.CUBE_SIZE,) * 3, wc.CUBE_RGBA[colour],
                        contype=_CUBE, conaffinity=_WORLD | _ROBOT | _CUBE)
            geom.mass = 0.05
            geom.friction = [1.0, 0.01, 0.001]
            cubes.append((name, colour))
            i += 1
    return cubes


def _chair_poses() -> dict[str, tuple[np.ndarray, tuple]]:
    """Start pose (pos, quat) of every chair body, from the workcell."""
    poses: dict[str, tuple[np.ndarray, tuple]] = {"right_side": (wc.RIGHT_SIDE_ORIGIN, (1, 0, 0, 0)),
                                                  "left_side": (wc.LEFT_SIDE_START, (1, 0, 0, 0))}
    for k in range(4):
        poses[f"rail_{k}"] = (wc.RAIL_STARTS[k], _QUAT_Z_TO_Y)
    for k in range(3):
        poses[f"screw_{k}"] = (wc.SCREW_STARTS[k], _QUAT_Z_TO_X)
    for k in range(2):
        poses[f"allen_key_{k}"] = (wc.ALLEN_KEY_STARTS[k], (1, 0, 0, 0))
    return poses


def seat_poses() -> dict[str, tuple[str, np.ndarray]]:
    """Magnet seats: part -> (seat body, (7,) pose of the part in the seat body's frame).

    Rails stand in ``RAIL_SLOTS`` on the right side, the left side lies at ``LEFT_SIDE_SEAT`` on top of the
    rails, screws sit in ``SCREW_HOLES`` of the left side. Rail k's default seat is slot k (the twin seats
    a rail in whichever free slot it is brought to).
    """
    seats = {}
    for k in range(4):
        local = wc.RAIL_SLOTS[k] - wc.RIGHT_SIDE_ORIGIN + np.array([0, 0, wc.RAIL_LENGTH / 2])
        seats[f"rail_{k}"] = ("right_side", np.concatenate([local, [1, 0, 0, 0]]))
    seats["left_side"] = ("right_side", np.concatenate([wc.LEFT_SIDE_SEAT - wc.RIGHT_SIDE_ORIGIN, [1, 0, 0, 0]]))
    for k in range(3):
        seats[f"screw_{k}"] = ("left_side", np.concatenate([wc.SCREW_HOLES[k] - wc.LEFT_SIDE_SEAT, [1, 0, 0, 0]]))
    return seats


def _place_chair(spec: mujoco.MjSpec) -> None:
    """Place the chair parts of the fragment (the scene's starting spec) at their start poses."""
    for name, (pos, quat) in _chair_poses().items():
        body = spec.body(name)
        body.pos, body.quat = list(pos), list(quat)
    for geom in spec.geoms:
        if geom.classname.name == "chair_collision":
            geom.contype, geom.conaffinity = _CHAIR, _FINGER


def _filter_robot_contacts(spec: mujoco.MjSpec, robot) -> None:
    """Robot collision geoms touch cubes; finger geoms also touch chair parts; the arm never sleeps."""
    finger_bodies = {j.parent.name for j in spec.joints
                     if j.name.startswith(robot.prefix) and "finger" in j.name}
    for geom in robot.geoms(spec):
        if geom.parent.name in finger_bodies:
            geom.contype, geom.conaffinity = _ROBOT | _FINGER, _CUBE | _CHAIR
        else:
            geom.contype, geom.conaffinity = _ROBOT, _CUBE
    root = spec.body(robot._root_body)
    movable = [b for b in root.find_all(mujoco.mjtObj.mjOBJ_BODY) if b.joints and b.parent.name == root.name]
    for body in movable:
        body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER


def _add_hand(spec: mujoco.MjSpec) -> None:
    """The mocap human hand: palm (its origin is the tracked hand position), fingers, thumb (the arm and
    the hand's collision capsule: :mod:`pace_twin.twin.body`)."""
    hand = spec.worldbody.add_body(name="human_hand", mocap=True, pos=list(wc.HUMAN_REST))
    skin = list(_HAND_RGBA)
    _visual(hand.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.04, 0.045, 0.012], rgba=skin))
    for k, x in enumerate((-0.027, -0.009, 0.009, 0.027)):
        _visual(hand.add_geom(name=f"finger_{k}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                              fromto=[x, 0.045, 0, x, 0.085 - 0.006 * abs(k - 1.5), -0.012], size=[0.008, 0, 0],
                              rgba=skin))
    _visual(hand.add_geom(name="thumb", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[-0.04, 0.0, 0, -0.07, 0.04, -0.01],
                          size=[0.009, 0, 0], rgba=skin))
    hand.add_site(name="human_hand", size=[0.01, 0.01, 0.01])


def _add_cameras_and_lights(spec: mujoco.MjSpec) -> None:
    world = spec.worldbody
    # name: (position, target, vertical field of view in degrees)
    views = {
        # high behind the Panda, beyond the warehouse table's far corner, 37 deg down: the three tables, the
        # arm and the bins; the human stands at the right, behind the assembly table, clear of the rest and
        # of the HUD (top left)
        "overview": ((-1.70, 2.20, 3.40), (0.05, -0.45, 1.05), 42.0),
        # back and up over the Panda's left shoulder, 39 deg down: the arm, the bins and the assembly table
        "shoulder": ((-1.10, 0.50, 2.40), (0.35, -0.40, 1.00), 58.0),
        "assembly": ((0.75, -0.32, 1.72), (-0.10, -0.80, 0.88), 50.0),
    }
    for name, (pos, target, fovy) in views.items():
        world.add_camera(name=name, pos=list(pos), quat=list(look_at_quat(pos, target)), fovy=fovy)
    for name, pos, direction, diffuse in (("key", (0.5, -0.5, 3.0), (-0.1, 0.1, -1.0), (0.7, 0.7, 0.7)),
                                          ("fill", (-2.0, 2.0, 2.5), (0.6, -0.6, -0.5), (0.3, 0.3, 0.3))):
        light = world.add_light(name=name, pos=list(pos), dir=list(direction), diffuse=list(diffuse))
        light.castshadow = False
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL


def _add_welds(spec: mujoco.MjSpec, robot_hand: str | None) -> None:
    seats = seat_poses()

    def weld(name, body1, body2, active, relpose=None, solref=(0.01, 1.0)):
        eq = spec.add_equality(name=name, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                               name1=body1, name2=body2, active=active)
        data = np.zeros(11)
        data[10] = 1.0  # torquescale
        if relpose is not None:
            data[3:10] = relpose
        eq.data = list(data) + [0.0] * (len(eq.data) - 11)
        eq.solref = list(solref)

    # relpose is body2 in body1's frame; the part is body2 so its pose is set in the other body's frame
    for part in CHAIR_PARTS:
        pos, quat = _chair_poses()[part]
        weld(f"{part}_rest", "world", part, True, np.concatenate([pos, quat]))
        if robot_hand is not None:
            weld(f"{part}_robot", robot_hand, part, False)
        weld(f"{part}_human", "human_hand", part, False)
        if part in seats:
            seat_body, rel = seats[part]
            weld(f"{part}_seat", seat_body, part, False, rel)


def build_spec(*, robot=True, robot_xml=None) -> tuple[mujoco.MjSpec, list[tuple[str, str]], object | None]:
    """The scene's MjSpec, the cubes ``[(body name, colour)]`` and the unbound robot adapter
    (:class:`pace_twin.twin.robot.RobotModel`; None without the robot).

    Args:
        robot: attach the Panda at ``ROBOT_BASE`` (``pace_twin.twin.robot``).
        robot_xml: path of another Panda MJCF (Menagerie names); None uses ours.
    """
    spec = mujoco.MjSpec.from_file(str(asset_path("ivar_chair", "chair.xml")))  # the chair parts
    spec.modelname = "pace_twin_workcell"
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # grasps hold by friction: elliptic friction cones with a high impedance ratio keep a held object from
    # creeping out of the pads (MuJoCo's soft contacts otherwise let a heavy part, the 1.5 kg side, slide)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    # bodies at rest (cubes in the tray, parts on the tables) sleep: physics costs only what moves
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    _add_statics(spec)
    cubes = _add_cubes(spec)
    _place_chair(spec)
    _add_hand(spec)
    add_human_body(spec, robot_bit=_ROBOT, human_bit=_HUMAN)
    add_hand_sensor(spec)  # the Xsens-like hand position (pace_twin.twin.sensor)
    _add_cameras_and_lights(spec)
    adapter = None
    if robot:
        from pace_twin.twin.robot import attach_panda

        adapter = attach_panda(spec, prefix=ROBOT_PREFIX, robot_xml=robot_xml)
        _filter_robot_contacts(spec, adapter)
    _add_welds(spec, adapter.hand_body if adapter is not None else None)
    return spec, cubes, adapter


@dataclass
class Scene:
    """The compiled workcell: model, cube table, and the ids the twin's logic needs.

    Attributes:
        model: the compiled MjModel (2 ms step).
        cubes: ``[(body name, colour)]`` in body order; ``cube_colour[i]`` the colour of cube i.
        robot: the robot adapter, or None for a scene without the Panda.
    """

    model: mujoco.MjModel
    cubes: list[tuple[str, str]]
    robot: object | None = None
    eq: dict[str, int] = field(default_factory=dict)
    body: dict[str, int] = field(default_factory=dict)
    qadr: dict[str, int] = field(default_factory=dict)
    dadr: dict[str, int] = field(default_factory=dict)
    hand_mocap: int = 0

    def __post_init__(self):
        m = self.model
        self.eq = {m.equality(i).name: i for i in range(m.neq)}
        self.body = {m.body(i).name: i for i in range(m.nbody)}
        for name in [c for c, _ in self.cubes] + list(CHAIR_PARTS):
            joint = m.joint(f"{name}_free")
            self.qadr[name] = int(joint.qposadr[0])
            self.dadr[name] = int(joint.dofadr[0])
        self.hand_mocap = int(m.body("human_hand").mocapid[0])
        self._eq_data0 = m.eq_data.copy()
        # collision geoms of every movable part, with their contact bits (switched off while the robot holds)
        self._contacts = {}
        for name in [c for c, _ in self.cubes] + list(CHAIR_PARTS):
            b = self.body[name]
            geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b and (m.geom_contype[g] or m.geom_conaffinity[g])]
            self._contacts[name] = (np.array(geoms), m.geom_contype[geoms].copy(), m.geom_conaffinity[geoms].copy())

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(self.model.camera(i).name for i in range(self.model.ncam))

    def pose(self, data: mujoco.MjData, name: str) -> np.ndarray:
        """(7,) world pose (pos, quat) of a free body from ``qpos``."""
        a = self.qadr[name]
        return data.qpos[a:a + 7].copy()

    def set_pose(self, data: mujoco.MjData, name: str, pos, quat=(1, 0, 0, 0)) -> None:
        """Teleport a free body (zero velocity)."""
        a, v = self.qadr[name], self.dadr[name]
        data.qpos[a:a + 3] = pos
        data.qpos[a + 3:a + 7] = quat
        data.qvel[v:v + 6] = 0.0

    def attach(self, data: mujoco.MjData, part: str, to: str, relpose=None) -> None:
        """Hold ``part`` by ``to`` in {"rest", "robot", "human", "seat"} and release every other hold.

        ``relpose`` (7,) is the part's pose in the holder's frame; None keeps the current relative pose
        (for ``seat``, the seated pose is the weld's own, so the part snaps into the seat). While the
        robot holds a part its contacts are off: the weld carries it, and the fingers resting on it
        would only cost contact computations.
        """
        if to not in ATTACHMENTS:
            raise ValueError(f"attach: to must be one of {ATTACHMENTS}, got {to!r}")
        key = f"{part}_{to}"
        if key not in self.eq:
            raise ValueError(f"attach: no weld {key!r} in the scene")
        for other in ATTACHMENTS:
            eq = self.eq.get(f"{part}_{other}")
            if eq is not None:
                data.eq_active[eq] = 0
        eq = self.eq[key]
        if relpose is not None:
            self.model.eq_data[eq, 3:10] = relpose
        elif to != "seat":
            holder = int(self.model.eq_obj1id[eq])
            self.model.eq_data[eq, 3:10] = weld_relpose(data, holder, self.body[part])
        data.eq_active[eq] = 1
        self._set_contacts(part, to != "robot")

    def _set_contacts(self, part: str, on: bool) -> None:
        geoms, contype, conaffinity = self._contacts[part]
        self.model.geom_contype[geoms] = contype if on else 0
        self.model.geom_conaffinity[geoms] = conaffinity if on else 0

    def release(self, data: mujoco.MjData, part: str) -> None:
        """Let go of every hold of ``part`` (a cube falls freely)."""
        for other in ATTACHMENTS:
            eq = self.eq.get(f"{part}_{other}")
            if eq is not None:
                data.eq_active[eq] = 0
        self._set_contacts(part, True)

    def reset(self, data: mujoco.MjData) -> None:
        """Back to the start: ``mj_resetData``, the welds' poses and every part's contacts as compiled."""
        self.model.eq_data[:] = self._eq_data0
        for part in self._contacts:
            self._set_contacts(part, True)
        mujoco.mj_resetData(self.model, data)

    def holder(self, data: mujoco.MjData, part: str) -> str | None:
        """Which hold is active for ``part`` (None when free)."""
        for other in ATTACHMENTS:
            eq = self.eq.get(f"{part}_{other}")
            if eq is not None and data.eq_active[eq]:
                return other
        return None


def build_scene(*, robot=True, robot_xml=None) -> Scene:
    """Compile the workcell (with the Panda unless ``robot=False``)."""
    spec, cubes, adapter = build_spec(robot=robot, robot_xml=robot_xml)
    model = spec.compile()
    if adapter is not None:
        cast("RobotModel", adapter).bind(model)
    return Scene(model, cubes, adapter)
