"""The authors' grasp checker's protocol (`label.protocol: authors`, docs/design.md §3).

Written from what `GraspStabilityChecker.get_label` in the authors' simulator (pb_robot,
`antipodalGraspPlanner.py`) does, in gnp's world (the hand fixed at the origin, the object
floating at the grasp pose, no gravity until the hold):

- 20 gravity directions spread over the plane perpendicular to the closing axis (theirs are the
  farthest-point spread of random angles, even up to a random phase; here the phase is 0);
- for each, from fully open: both fingers close at 2 cm/s under velocity control capped at the
  grasp force F, until the motor has sat at its cap on 40 steps; then gravity is 10 m/s² along
  the direction and each finger pushes with F (torque control) for 100 steps (0.42 s);
- the grasp is unstable at the first direction whose END pose lies more than 2 cm from the pose
  after closing. Their 10° rotation test compares the arc-cosine of the quaternions' dot product
  (half the angle, in radians) with 10, so it never fires: it is left out. They test no contact.

Their world, where it differs from gnp's: 300 solver iterations; the object's spinning friction
0.005 (which Bullet adds to the fingers' torsional friction whatever μ is: the one difference that
decides many labels, docs/design.md §3) and Bullet's default damping (0.04); its inertia the one
Bullet computes for a shape without one (its bounding box's, put at the CoM unshifted); the
fingers gear-coupled so that they move symmetrically. Their gravity vectors also carry the hand's position (a homogeneous coordinate
where a direction was meant), about 1 % of g; that is kept, so the labels follow theirs. Not
reproduced: their hand floats, held by a 100 N constraint, with 1 kg fingers; gnp's is fixed.
"""

from __future__ import annotations

import numpy as np

from gnp.objects.dynamics import Dynamics
from gnp.objects.geometry import Geometry
from gnp.runtime import import_pybullet
from gnp.sim.hand import matmul

pb = import_pybullet()

N_DIRECTIONS = 20
ACCELERATION = 10.0
"""Gravity during the hold (m/s²)."""
HOLD_STEPS = 100
MAX_TRANSLATION = 0.02
"""End-pose displacement of the object (m) above which a direction fails."""
CLOSE_SPEED = 0.02
"""Finger closing speed (m/s)."""
SATURATED_STEPS = 40
"""Closing ends once the finger motor has been at its force cap on this many steps."""
MAX_CLOSE_STEPS = 2000
"""A bound on closing (8 s): the fingers meet the object or their joint limit long before."""
SOLVER_ITERATIONS = 300
OBJECT_DYNAMICS = {"spinningFriction": 0.005, "linearDamping": 0.04, "angularDamping": 0.04}
"""The object's contact and damping settings in their world (`pb.changeDynamics` keywords)."""


def inertia(geometry: Geometry, dynamics: Dynamics) -> tuple[np.ndarray, np.ndarray]:
    """Body axes [3, 3] and moments [3] as Bullet computes them for their URDF: the bounding
    box's inertia along the object's axes, about the CoM without the parallel-axis shift."""
    extent = np.ptp(np.asarray(geometry.mesh.vertices), axis=0)
    sq = extent**2
    moments = dynamics.mass / 12.0 * np.array([sq[1] + sq[2], sq[0] + sq[2], sq[0] + sq[1]])
    return np.eye(3), moments


def couple_fingers(client: int, hand: int) -> None:
    """Gear the two finger joints together (ratio -1) as their floating hand does."""
    c = pb.createConstraint(hand, 1, hand, 0, jointType=pb.JOINT_GEAR, jointAxis=[1, 0, 0],
                            parentFramePosition=[0, 0, 0], childFramePosition=[0, 0, 0],
                            physicsClientId=client)
    pb.changeConstraint(c, gearRatio=-1, erp=0.1, maxForce=10000, physicsClientId=client)


def gravity_vectors(directions: np.ndarray, hand_rot: np.ndarray, hand_pos: np.ndarray) -> np.ndarray:
    """Their gravity [n, 3] in the hand frame for unit `directions` [n, 3] (hand frame) and the
    hand's pose in the object frame: ACCELERATION along each, plus the hand's position."""
    return ACCELERATION * directions + matmul(hand_rot.T, hand_pos)


def close(client: int, hand: int, force: float) -> None:
    """Close both fingers at CLOSE_SPEED, each capped at `force`, until the cap has held on
    SATURATED_STEPS steps (not necessarily in a row)."""
    for j in (0, 1):
        pb.setJointMotorControl2(hand, j, pb.VELOCITY_CONTROL, targetVelocity=-CLOSE_SPEED,
                                 force=force, physicsClientId=client)
    saturated = 0
    for _ in range(MAX_CLOSE_STEPS):
        pb.stepSimulation(physicsClientId=client)
        applied = pb.getJointState(hand, 0, physicsClientId=client)[3]
        saturated += abs(applied) + 0.01 >= force
        if saturated >= SATURATED_STEPS:
            break


def hold(client: int, hand: int, body: int, gravity: np.ndarray, force: float) -> tuple[tuple, tuple]:
    """Gravity `gravity` for HOLD_STEPS with each finger pushing `force`; the object's poses
    (position, quaternion) where closing left it and at the end."""
    start = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    for j in (0, 1):
        pb.setJointMotorControl2(hand, j, pb.VELOCITY_CONTROL, force=0, physicsClientId=client)
    pb.setGravity(*gravity.tolist(), physicsClientId=client)
    for _ in range(HOLD_STEPS):
        pb.setJointMotorControlArray(hand, [0, 1], pb.TORQUE_CONTROL, forces=[-force, -force],
                                     physicsClientId=client)
        pb.stepSimulation(physicsClientId=client)
    pb.setGravity(0, 0, 0, physicsClientId=client)
    return start, pb.getBasePositionAndOrientation(body, physicsClientId=client)
