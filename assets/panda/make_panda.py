"""Generate the project's Franka Emika Panda: ``panda.xml`` and low-polygon OBJ meshes in this folder.

Everything comes from the docs/workcell.md numbers held in ``pace_twin/twin/_panda_facts.py``: the body frames
follow the modified DH (Craig) table, joint ranges and torque limits are the datasheet's, the link
masses are the identified ones. Each link's shape is a handful of capsules (collision geometry) whose
solid volume also gives the link's centre of mass and inertia (scaled to the identified mass); the
visual meshes are the same shapes made with trimesh at low tessellation (a few hundred triangles a link).

Run from the repository root::

    .venv/bin/python assets/panda/make_panda.py

Conventions of the generated model (``pace_twin.twin.robot`` relies on them):

- joints ``joint1..joint7`` (hinges about each body's z axis), position actuators ``actuator1..7``;
- fingers ``finger_joint1/2`` (slides, 0..0.04 m each, kept equal by a joint equality), one position
  actuator ``gripper`` on the tendon ``split`` = finger_joint1 + finger_joint2 whose control is the
  opening width in metres (0..0.08), force limited to the 70 N grasp force;
- site ``tcp`` at the fingertip centre, 0.103 m beyond the flange, on the hand frame (the flange
  rotated -pi/4 about z); site ``flange`` on the flange;
- every robot body has ``gravcomp="1"``; robot collision geoms have ``contype=2 conaffinity=1``, so the
  robot never collides with itself but does with any geom left at MuJoCo's default (1, 1);
- keyframe ``home``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from pace_twin.files import atomic_write_text  # noqa: E402
from pace_twin.twin._panda_facts import (  # noqa: E402
    DH,
    FLANGE_D,
    GRIPPER_FORCE,
    GRIPPER_STROKE,
    HAND_MASS,
    HAND_YAW,
    HOME_Q,
    LINK_MASSES,
    Q_MAX,
    Q_MIN,
    TAU_MAX,
    TCP_OFFSET,
)

# --- shapes, in each body's own frame: ("capsule", p0, p1, radius) or ("box", centre, half_size) ------

FINGER_BASE = 0.0584  # finger body origin above the hand frame (m)
PAD_HALF = np.array([0.010, 0.006, 0.009])  # finger pad half size (m)
PAD_CENTRE = np.array([0.0, PAD_HALF[1], TCP_OFFSET - FINGER_BASE])  # pad centre at the TCP height

LINK_SHAPES: dict[str, list[tuple]] = {
    "link0": [("capsule", (-0.04, 0.0, 0.06), (0.0, 0.0, 0.06), 0.085)],
    "link1": [("capsule", (0.0, 0.0, -0.19), (0.0, 0.0, -0.05), 0.065)],
    "link2": [("capsule", (0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.06)],
    "link3": [("capsule", (0.0, 0.0, -0.27), (0.0, 0.0, -0.06), 0.055), ("capsule", (0.0, 0.0, 0.0), (0.0825, 0.0, 0.0), 0.055)],
    "link4": [("capsule", (0.0, 0.0, -0.055), (0.0, 0.0, 0.055), 0.055), ("capsule", (0.0, 0.0, 0.0), (-0.0825, 0.09, 0.0), 0.05)],
    "link5": [("capsule", (0.0, 0.0, -0.27), (0.0, 0.0, -0.07), 0.05)],
    "link6": [("capsule", (0.0, 0.0, -0.05), (0.0, 0.0, 0.04), 0.05), ("capsule", (0.0, 0.0, 0.0), (0.088, 0.0, 0.0), 0.045)],
    "link7": [("capsule", (0.0, 0.0, -0.03), (0.0, 0.0, 0.08), 0.045)],
    "hand": [("capsule", (0.0, -0.08, 0.03), (0.0, 0.08, 0.03), 0.03), ("capsule", (0.0, 0.0, 0.0), (0.0, 0.0, 0.02), 0.035)],
    "finger": [("box", (0.0, 0.009, 0.0225), (0.009, 0.009, 0.0225)), ("box", tuple(PAD_CENTRE), tuple(PAD_HALF))],
}
FINGER_MASS = 0.015  # kg each; the hand body takes the rest of HAND_MASS


def _segment_transform(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """4x4 transform taking a z-aligned primitive centred at the origin onto the segment p0 -> p1."""
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    transform = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis / length) if length > 0 else np.eye(4)
    transform = np.array(transform, dtype=float)
    transform[:3, 3] = (p0 + p1) / 2
    return transform


def shape_mesh(shape: tuple, sections: int) -> trimesh.Trimesh:
    """Triangle mesh of one primitive."""
    if shape[0] == "capsule":
        p0, p1, radius = np.asarray(shape[1], float), np.asarray(shape[2], float), float(shape[3])
        length = float(np.linalg.norm(p1 - p0))
        mesh = trimesh.creation.capsule(height=length, radius=radius, count=[sections, sections // 2 + 1])
        mesh.apply_transform(_segment_transform(p0, p1))
        return mesh
    centre, half = np.asarray(shape[1], float), np.asarray(shape[2], float)
    mesh = trimesh.creation.box(extents=2 * half)
    mesh.apply_translation(centre)
    return mesh


def link_mesh(shapes: list[tuple], sections: int = 10) -> trimesh.Trimesh:
    return trimesh.util.concatenate([shape_mesh(s, sections) for s in shapes])


def mass_properties(shapes: list[tuple], mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass (3,) and full inertia about it (6,: xx yy zz xy xz yz) of the solid shapes."""
    mesh = link_mesh(shapes, sections=24)  # finer than the visual mesh: volumes closer to the true solids
    mesh.density = mass / mesh.volume
    com = np.asarray(mesh.center_mass)
    inertia = np.asarray(mesh.moment_inertia)  # about the centre of mass
    return com, np.array([inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]])


def _fmt(values) -> str:
    return " ".join(f"{round(float(v), 10) + 0.0:.9g}" for v in np.ravel(values))  # no 1e-19 noise, no -0


def _quat_rotx(alpha: float) -> np.ndarray:
    return np.array([np.cos(alpha / 2), np.sin(alpha / 2), 0.0, 0.0])


def _quat_rotz(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def _collision_geoms(shapes: list[tuple], indent: str, cls: str = "collision") -> list[str]:
    lines = []
    for shape in shapes:
        if shape[0] == "capsule":
            lines.append(f'{indent}<geom class="{cls}" type="capsule" fromto="{_fmt(shape[1])} {_fmt(shape[2])}" size="{shape[3]:.9g}"/>')
        else:
            lines.append(f'{indent}<geom class="{cls}" type="box" pos="{_fmt(shape[1])}" size="{_fmt(shape[2])}"/>')
    return lines


def _inertial(shapes: list[tuple], mass: float, indent: str) -> str:
    com, inertia = mass_properties(shapes, mass)
    return f'{indent}<inertial pos="{_fmt(com)}" mass="{mass:.9g}" fullinertia="{_fmt(inertia)}"/>'


def build_xml() -> str:
    """The MJCF text of the Panda (meshes referenced by file name in this folder)."""
    hand_mass = HAND_MASS - 2 * FINGER_MASS
    out = [
        "<!-- Generated by assets/panda/make_panda.py from docs/workcell.md numbers. Do not edit by hand. -->",
        '<mujoco model="panda">',
        '  <compiler angle="radian" meshdir="." autolimits="true"/>',
        '  <option timestep="0.002" integrator="implicitfast"/>',
        "  <default>",
        '    <default class="panda">',
        '      <joint armature="0.1" damping="1"/>',
        '      <default class="visual">',
        '        <geom type="mesh" contype="0" conaffinity="0" group="2" density="0"/>',
        "      </default>",
        '      <default class="collision">',
        '        <geom contype="2" conaffinity="1" group="3" density="0" rgba="0.6 0.6 0.6 0.4"/>',
        '        <default class="pad">',
        '          <geom friction="1.5 0.01 0.001" condim="4" solref="0.004 1" priority="1"/>',
        "        </default>",
        "      </default>",
        '      <default class="wrist">',
        '        <joint armature="0.05" damping="0.5"/>',
        "      </default>",
        '      <default class="finger">',
        '        <joint type="slide" axis="0 1 0" range="0 0.04" armature="0.05" damping="2"/>',
        "      </default>",
        "    </default>",
        "  </default>",
        "  <asset>",
        '    <material name="panda_white" rgba="0.93 0.93 0.92 1" specular="0.3" shininess="0.4"/>',
        '    <material name="panda_dark" rgba="0.18 0.18 0.2 1" specular="0.3" shininess="0.4"/>',
    ]
    for name in LINK_SHAPES:
        out.append(f'    <mesh name="{name}" file="{name}.obj"/>')
    out += ["  </asset>", "  <worldbody>"]

    def material(name: str) -> str:
        return "panda_dark" if name in ("link7", "hand", "finger") else "panda_white"

    # link0 sits on the world; link1..7 follow the DH rows.
    indent = "    "
    out.append(f'{indent}<body name="link0" childclass="panda" gravcomp="1">')
    out.append(_inertial(LINK_SHAPES["link0"], LINK_MASSES[0], indent + "  "))
    out.append(f'{indent}  <geom class="visual" mesh="link0" material="{material("link0")}"/>')
    out += _collision_geoms(LINK_SHAPES["link0"], indent + "  ")
    for i in range(7):
        a, d, alpha = DH[i]
        name = f"link{i + 1}"
        indent = "    " + "  " * (i + 1)
        pos = np.array([a, -np.sin(alpha) * d, np.cos(alpha) * d])  # RotX(alpha) @ (a, 0, d)
        out.append(f'{indent}<body name="{name}" pos="{_fmt(np.round(pos, 12))}" quat="{_fmt(np.round(_quat_rotx(alpha), 12))}" gravcomp="1">')
        out.append(_inertial(LINK_SHAPES[name], LINK_MASSES[i + 1], indent + "  "))
        cls = ' class="wrist"' if i >= 4 else ""
        out.append(f'{indent}  <joint name="joint{i + 1}"{cls} axis="0 0 1" range="{Q_MIN[i]:.9g} {Q_MAX[i]:.9g}"/>')
        out.append(f'{indent}  <geom class="visual" mesh="{name}" material="{material(name)}"/>')
        out += _collision_geoms(LINK_SHAPES[name], indent + "  ")
    indent = "    " + "  " * 8
    out.append(f'{indent}<site name="flange" pos="0 0 {FLANGE_D:.9g}" size="0.005" rgba="1 0 0 0.5" group="4"/>')
    out.append(f'{indent}<body name="hand" pos="0 0 {FLANGE_D:.9g}" quat="{_fmt(_quat_rotz(HAND_YAW))}" gravcomp="1">')
    out.append(_inertial(LINK_SHAPES["hand"], hand_mass, indent + "  "))
    out.append(f'{indent}  <geom class="visual" mesh="hand" material="panda_dark"/>')
    out += _collision_geoms(LINK_SHAPES["hand"], indent + "  ")
    out.append(f'{indent}  <site name="tcp" pos="0 0 {TCP_OFFSET:.9g}" size="0.006" rgba="0 1 0 0.5" group="4"/>')
    for k, (side, quat) in enumerate((("left_finger", "1 0 0 0"), ("right_finger", "0 0 0 1")), start=1):
        fi = indent + "  "
        out.append(f'{fi}<body name="{side}" pos="0 0 {FINGER_BASE:.9g}" quat="{quat}" gravcomp="1">')
        out.append(_inertial(LINK_SHAPES["finger"], FINGER_MASS, fi + "  "))
        out.append(f'{fi}  <joint name="finger_joint{k}" class="finger"/>')
        out.append(f'{fi}  <geom class="visual" mesh="finger" material="panda_dark"/>')
        shapes = LINK_SHAPES["finger"]
        out += _collision_geoms(shapes[:1], fi + "  ")
        out += _collision_geoms(shapes[1:], fi + "  ", cls="pad")
        out.append(f"{fi}</body>")
    out.append(f"{indent}</body>")
    for i in range(7, -1, -1):
        out.append("    " + "  " * i + "</body>")
    out.append("  </worldbody>")

    out += [
        "  <tendon>",
        '    <fixed name="split">',
        '      <joint joint="finger_joint1" coef="1"/>',
        '      <joint joint="finger_joint2" coef="1"/>',
        "    </fixed>",
        "  </tendon>",
        "  <equality>",
        '    <joint joint1="finger_joint1" joint2="finger_joint2" polycoef="0 1 0 0 0" solref="0.005 1"/>',
        "  </equality>",
        "  <actuator>",
    ]
    # Gains: stiff enough that a velocity-feedforward PD (see RobotModel.command) tracks planned motion
    # to a few milliradians at the 2 ms step; forces capped at the datasheet torques.
    for i in range(7):
        kp, kv = (4500.0, 450.0) if i < 4 else (2000.0, 200.0)
        out.append(
            f'    <position name="actuator{i + 1}" class="panda" joint="joint{i + 1}" kp="{kp:g}" kv="{kv:g}" '
            f'ctrlrange="{Q_MIN[i]:.9g} {Q_MAX[i]:.9g}" forcerange="{-TAU_MAX[i]:g} {TAU_MAX[i]:g}"/>'
        )
    out.append(
        f'    <position name="gripper" class="panda" tendon="split" kp="2000" kv="40" ctrlrange="0 {GRIPPER_STROKE:g}" '
        f'forcerange="{-GRIPPER_FORCE:g} {GRIPPER_FORCE:g}"/>'
    )
    out.append("  </actuator>")
    half = GRIPPER_STROKE / 2
    out += [
        "  <keyframe>",
        f'    <key name="home" qpos="{_fmt(HOME_Q)} {half:g} {half:g}" ctrl="{_fmt(HOME_Q)} {GRIPPER_STROKE:g}"/>',
        "  </keyframe>",
        "</mujoco>",
        "",
    ]
    return "\n".join(out)


def write_meshes(folder: Path = HERE) -> int:
    """Write one OBJ per link; returns the total triangle count."""
    total = 0
    for name, shapes in LINK_SHAPES.items():
        mesh = link_mesh(shapes)
        total += len(mesh.faces)
        text = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False, digits=5)
        atomic_write_text(folder / f"{name}.obj", f"# Generated by assets/panda/make_panda.py\n{text}")
    return total


def main() -> None:
    triangles = write_meshes()
    atomic_write_text(HERE / "panda.xml", build_xml())
    for path in [HERE / "panda.xml", *HERE.glob("*.obj")]:
        path.chmod(0o644)  # the temporary file behind the atomic write is private
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(HERE / "panda.xml"))
    print(f"wrote {HERE / 'panda.xml'}: nq={model.nq} nu={model.nu} nbody={model.nbody}, {triangles} visual triangles")


if __name__ == "__main__":
    main()
