"""Generate the IKEA Ivar chair parts: low-polygon OBJ meshes (trimesh) and an MJCF fragment.

Run from the repository root::

    .venv/bin/python assets/ivar_chair/make_chair.py

Every number comes from ``pace_twin.tasks.workcell`` (the Ivar dimensions of docs/workcell.md: W 0.39, D 0.50,
H 0.88, seat height 0.45 m). Parts, each in its own body frame:

- ``right_side`` / ``left_side``: a ladder-like side frame: a front and a back leg (square section
  ``leg_section``, length = chair height) joined by three cross bars (lower stretcher at 0.15 m, seat bar
  at the seat height, back bar near the top). Frame: origin at the foot of the front leg, legs along +x,
  front-to-back along +y, thickness along +z (the lying pose of ``workcell.RIGHT_SIDE_ORIGIN``).
- ``rail_0..3``: a rail of section ``RAIL_SECTION`` and length ``RAIL_LENGTH``, origin at its centre, long
  axis along +z (its seated, vertical pose).
- ``screw_0..2``: an 8-sided shaft and head, origin at the underside of the head, shaft along -z.
- ``allen_key_0..1``: an L-shaped hexagonal key, origin at the middle of its long arm (along +x), short
  arm along +y (lying flat).

The fragment ``chair.xml`` holds the meshes and one body per part at the origin (movable parts carry a
free joint); the scene (``pace_twin.twin.scene``) places them from ``pace_twin.tasks.workcell``. Visual
geoms are the meshes (group 2, no contacts); collision geoms are primitive boxes/capsules (group 3).
Sites: ``*_grasp`` where the robot grips a part, ``left_side_handle`` where the human holds the side
during co-transport, ``allen_key_*_tip`` the short arm's tip.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))  # run from a checkout without installing

from pace_twin.tasks.workcell import CHAIR, RAIL_LENGTH, RAIL_SECTION  # noqa: E402

PINE_DENSITY = 500.0  # kg/m^3
STEEL_DENSITY = 7800.0
SIDE_BARS_X = (0.15, CHAIR.seat_height, CHAIR.height - 0.08)  # cross bars along the legs, m
SCREW_SHAFT = (0.003, 0.040)  # radius, length, m
SCREW_HEAD = (0.006, 0.004)
KEY_LONG, KEY_SHORT, KEY_HEX = 0.10, 0.03, 0.004  # arm lengths and hexagon width across flats, m
#: Where the robot grips the side: on the seat bar, at the point along it that the Panda reaches (pointing
#: down) both on the warehouse table (``LEFT_SIDE_START``) and at the seat (``LEFT_SIDE_SEAT``); the
#: twin's skills read it from the ``left_side_grasp`` site.
SIDE_GRASP = (CHAIR.seat_height, 0.31, CHAIR.leg_section / 2)
#: Where the human holds the side: the top of the front leg, at the seat height.
SIDE_HANDLE = (CHAIR.seat_height, CHAIR.leg_section / 2, CHAIR.leg_section)


def side_boxes() -> list[tuple[np.ndarray, np.ndarray]]:
    """The side frame as (centre (3,), full size (3,)) boxes in the side's frame: 2 legs, 3 bars."""
    s, b = CHAIR.leg_section, CHAIR.bar_section
    boxes = [
        (np.array([CHAIR.height / 2, s / 2, s / 2]), np.array([CHAIR.height, s, s])),
        (np.array([CHAIR.height / 2, CHAIR.depth - s / 2, s / 2]), np.array([CHAIR.height, s, s])),
    ]
    inner = CHAIR.depth - 2 * s
    for x in SIDE_BARS_X:
        boxes.append((np.array([x, CHAIR.depth / 2, s / 2]), np.array([b, inner, b])))
    return boxes


def _box(centre, size) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=size, transform=trimesh.transformations.translation_matrix(centre))


def side_mesh() -> trimesh.Trimesh:
    return trimesh.util.concatenate([_box(c, s) for c, s in side_boxes()])


def rail_mesh() -> trimesh.Trimesh:
    return _box((0, 0, 0), (RAIL_SECTION[0], RAIL_SECTION[1], RAIL_LENGTH))


def screw_mesh() -> trimesh.Trimesh:
    (r, length), (rh, h) = SCREW_SHAFT, SCREW_HEAD
    shaft = trimesh.creation.cylinder(radius=r, height=length, sections=8,
                                      transform=trimesh.transformations.translation_matrix((0, 0, -length / 2)))
    head = trimesh.creation.cylinder(radius=rh, height=h, sections=8,
                                     transform=trimesh.transformations.translation_matrix((0, 0, h / 2)))
    return trimesh.util.concatenate([shaft, head])


def allen_key_mesh() -> trimesh.Trimesh:
    radius = KEY_HEX / np.sqrt(3.0)  # circumradius of the hexagon
    rot_x = trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0))  # cylinder z -> x
    long_arm = trimesh.creation.cylinder(radius=radius, height=KEY_LONG, sections=6, transform=rot_x)
    rot_y = trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0))  # cylinder z -> y
    rot_y[:3, 3] = (KEY_LONG / 2, KEY_SHORT / 2, 0)
    short_arm = trimesh.creation.cylinder(radius=radius, height=KEY_SHORT, sections=6, transform=rot_y)
    return trimesh.util.concatenate([long_arm, short_arm])


def _v(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def fragment_xml() -> str:
    """The MJCF fragment: assets, and one body per part at the origin."""
    lines = [
        '<mujoco model="ivar_chair">',
        "  <!-- Generated by assets/ivar_chair/make_chair.py from pace_twin/tasks/workcell.py; do not edit. -->",
        '  <compiler angle="radian" meshdir="meshes"/>',
        "  <default>",
        '    <default class="chair_visual"><geom type="mesh" contype="0" conaffinity="0" group="2" mass="0"/></default>',
        '    <default class="chair_collision"><geom group="3" rgba="0.6 0.5 0.3 0.3" friction="1 0.01 0.001"/></default>',
        "  </default>",
        "  <asset>",
        '    <material name="pine" rgba="0.86 0.70 0.48 1"/>',
        '    <material name="steel" rgba="0.55 0.56 0.60 1" specular="0.8" shininess="0.6"/>',
    ]
    for mesh in ("side", "rail", "screw", "allen_key"):
        lines.append(f'    <mesh name="{mesh}" file="{mesh}.obj"/>')
    lines += ["  </asset>", "  <worldbody>"]

    def side(name: str, free: bool) -> None:
        lines.append(f'    <body name="{name}">')
        if free:
            lines.append(f'      <freejoint name="{name}_free"/>')
        lines.append(f'      <geom name="{name}_visual" class="chair_visual" mesh="side" material="pine"/>')
        for k, (c, size) in enumerate(side_boxes()):
            lines.append(f'      <geom name="{name}_box{k}" class="chair_collision" type="box" pos="{_v(c)}" '
                         f'size="{_v(size / 2)}" density="{PINE_DENSITY:g}"/>')
        lines.append(f'      <site name="{name}_grasp" pos="{_v(SIDE_GRASP)}" size="0.01"/>')
        lines.append(f'      <site name="{name}_handle" pos="{_v(SIDE_HANDLE)}" size="0.01"/>')
        lines.append("    </body>")

    side("right_side", free=False)
    side("left_side", free=True)
    for k in range(4):
        lines += [
            f'    <body name="rail_{k}">',
            f'      <freejoint name="rail_{k}_free"/>',
            f'      <geom name="rail_{k}_visual" class="chair_visual" mesh="rail" material="pine"/>',
            f'      <geom name="rail_{k}_box" class="chair_collision" type="box" '
            f'size="{_v((RAIL_SECTION[0] / 2, RAIL_SECTION[1] / 2, RAIL_LENGTH / 2))}" density="{PINE_DENSITY:g}"/>',
            "    </body>",
        ]
    (r, length), (rh, h) = SCREW_SHAFT, SCREW_HEAD
    for k in range(3):
        lines += [
            f'    <body name="screw_{k}">',
            f'      <freejoint name="screw_{k}_free"/>',
            f'      <geom name="screw_{k}_visual" class="chair_visual" mesh="screw" material="steel"/>',
            f'      <geom name="screw_{k}_head" class="chair_collision" type="cylinder" pos="0 0 {h / 2:g}" '
            f'size="{rh:g} {h / 2:g}" density="{STEEL_DENSITY:g}"/>',
            f'      <geom name="screw_{k}_shaft" class="chair_collision" type="cylinder" pos="0 0 {-length / 2:g}" '
            f'size="{r:g} {length / 2:g}" density="{STEEL_DENSITY:g}"/>',
            "    </body>",
        ]
    half = KEY_HEX / 2
    for k in range(2):
        lines += [
            f'    <body name="allen_key_{k}">',
            f'      <freejoint name="allen_key_{k}_free"/>',
            f'      <geom name="allen_key_{k}_visual" class="chair_visual" mesh="allen_key" material="steel"/>',
            f'      <geom name="allen_key_{k}_long" class="chair_collision" type="box" '
            f'size="{KEY_LONG / 2:g} {half:g} {half:g}" density="{STEEL_DENSITY:g}"/>',
            f'      <geom name="allen_key_{k}_short" class="chair_collision" type="box" '
            f'pos="{KEY_LONG / 2:g} {KEY_SHORT / 2:g} 0" size="{half:g} {KEY_SHORT / 2:g} {half:g}" '
            f'density="{STEEL_DENSITY:g}"/>',
            f'      <site name="allen_key_{k}_grasp" pos="0 0 0" size="0.006"/>',
            f'      <site name="allen_key_{k}_tip" pos="{KEY_LONG / 2:g} {KEY_SHORT:g} 0" size="0.004"/>',
            "    </body>",
        ]
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


def main() -> None:
    meshes = {"side": side_mesh(), "rail": rail_mesh(), "screw": screw_mesh(), "allen_key": allen_key_mesh()}
    (HERE / "meshes").mkdir(exist_ok=True)
    for name, mesh in meshes.items():
        mesh.export(HERE / "meshes" / f"{name}.obj", file_type="obj", include_normals=False)
    (HERE / "chair.xml").write_text(fragment_xml())
    total = sum(len(m.faces) for m in meshes.values())
    print(f"wrote {HERE / 'chair.xml'} and {len(meshes)} meshes ({total} triangles): "
          + ", ".join(f"{n} {len(m.faces)}" for n, m in meshes.items()))


if __name__ == "__main__":
    main()
