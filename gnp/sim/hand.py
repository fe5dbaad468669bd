"""The floating Panda hand: URDF built from the meshes shipped in `pybullet_data/franka_panda`.

Hand frame (as in Franka's URDF): y is the closing axis (left finger moves along +y), z is the
approach direction. The finger pads' centre sits `PAD_DEPTH` along z from the hand origin.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import numpy as np
import pybullet_data

FINGER_OPEN = 0.04
"""Travel of each finger when fully open (m): an 8 cm opening."""
FINGER_JOINT_Z = 0.0584
PAD_DEPTH = FINGER_JOINT_Z + 0.045
"""Hand z of the centre of the finger pads (the pads span finger-local z 0.036–0.054)."""
FINGER_FRICTION = 1.0
FINGER_SPINNING_FRICTION = 0.01
"""Soft-finger torsional friction (m): Bullet limits each contact's torsion to
spinning_finger·μ_object·N, so each finger resists up to 0.01·μ·F about the closing axis (a
1 cm effective pad radius). Franka's URDF value 0.1 made grasps nearly immune to torque, so the
grasp–CoM distance hardly mattered; 0 left even centred grasps free to spin."""

_URDF = """<?xml version="1.0"?>
<robot name="panda_hand">
  <link name="hand">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.81"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <collision><geometry><mesh filename="{meshes}/hand.obj"/></geometry></collision>
  </link>
  {fingers}
</robot>
"""

_FINGER = """
  <link name="{side}_finger">
    <contact><friction_anchor/><stiffness value="30000.0"/><damping value="1000.0"/>
      <spinning_friction value="{spinning}"/><lateral_friction value="{friction}"/></contact>
    <inertial><origin xyz="0 {sign}0.01 0.02"/><mass value="0.1"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <collision><origin rpy="0 0 {yaw}"/>
      <geometry><mesh filename="{meshes}/finger.obj"/></geometry></collision>
  </link>
  <joint name="{side}_finger_joint" type="prismatic">
    <parent link="hand"/><child link="{side}_finger"/>
    <origin xyz="0 0 {joint_z}"/><axis xyz="0 {sign}1 0"/>
    <limit effort="100" lower="0.0" upper="{open}" velocity="1.0"/>
  </joint>
"""


@functools.cache
def hand_urdf() -> Path:
    """Path of the hand URDF (written once per process to a temporary folder)."""
    meshes = Path(pybullet_data.getDataPath()) / "franka_panda" / "meshes" / "collision"
    fingers = "".join(
        _FINGER.format(side=side, sign=sign, yaw=yaw, meshes=meshes, joint_z=FINGER_JOINT_Z,
                       open=FINGER_OPEN, friction=FINGER_FRICTION,
                       spinning=FINGER_SPINNING_FRICTION)
        for side, sign, yaw in (("left", "", 0.0), ("right", "-", np.pi))
    )
    path = Path(tempfile.mkdtemp(prefix="gnp-hand-")) / "panda_hand.urdf"
    path.write_text(_URDF.format(meshes=meshes, fingers=fingers))
    return path


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for small matrices (or b a vector) without BLAS, so that every CPU gets the same bits.

    OpenBLAS picks its kernels by CPU, and a pose's last bits differ between them; the contact
    dynamics amplify that to millimetres of a label's measured slide (docs/design.md §12, *One
    dataset per hash*). Products and sums elementwise are IEEE operations, the same everywhere."""
    if b.ndim == 1:
        return (a * b).sum(-1)
    return (a[..., :, :, None] * b[..., None, :, :]).sum(-2)


def hand_in_object(rotation: np.ndarray, center: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hand poses [n,3,3], [n,3] in the object frame for gripper frames (x: closing, z: approach).

    The hand's y axis is the closing axis and its z the approach; its origin sits PAD_DEPTH
    behind the grasp centre so that the pads close on the two contacts.
    """
    x, z = rotation[:, :, 0], rotation[:, :, 2]
    hand_rot = np.stack([np.cross(x, z), x, z], axis=2)
    return hand_rot, center - PAD_DEPTH * z
