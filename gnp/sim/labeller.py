"""Grasp stability labels in PyBullet (docs/design.md §3): close at the grasp force, then perturb.

Protocol: the hand is fixed at the world origin (a rigid hold), the object floats at the grasp
pose with no gravity. Both fingers close under velocity control capped at the grasp force F
(each finger pushes with at most F). Then, for each of `n_directions` directions evenly spread
in the plane perpendicular to the closing axis, gravity is set to `acceleration` along it for
`hold_s`: the grasp is unstable if the object moves more than `max_translation` or rotates more
than `max_rotation_deg` relative to the hand, or loses contact with a finger. With
`criterion: translation` the rotation test is off. `protocol: authors` runs the authors'
checker's own schedule, hold and end-pose test instead (`gnp.sim.authors`).

Two modes give the same labels up to the slip threshold's chaos (`gnp bench sim` measures it):
- ``fast``: one world per object (the object body is built once); the fingers start 2 mm
  outside their contacts (outside the collision parts, where those bulge past the mesh on the
  grasp axis); the closed state is saved and restored for every direction; the
  directions are tried riskiest first (largest torque about the closing axis), with an exit
  at the first failing one, as soon as a threshold is crossed, or once the object creeps
  steadily well inside both thresholds; `solver_iterations` per step.
- ``reference``: a fresh world for every grasp, from fully open, `reference_solver_iterations`,
  a re-close before every direction and all directions simulated to the end.

The object body's frame is its principal frame at the centre of mass, so that PyBullet's base
pose (always the CoM frame) and the body frame coincide. The module stays whole: both modes are
one `Labeller` over the same world, its saved states and the same stability test.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from gnp.config import LabelConfig
from gnp.objects.dynamics import Dynamics, principal_frame
from gnp.objects.geometry import Geometry
from gnp.runtime import import_pybullet
from gnp.sim import authors
from gnp.sim.grasps import Grasps, perpendicular
from gnp.sim.hand import FINGER_OPEN, PAD_DEPTH, hand_in_object, hand_urdf, matmul

pb = import_pybullet()

DT = 1.0 / 240.0
CLOSE_SPEED = 0.1
"""Finger closing speed (m/s)."""
SETTLE_STEPS = 10
"""Steps the fingers must have been still before closing counts as done."""
CHECK_EVERY = 3
"""Fast mode: steps between early-exit checks while holding."""
REFERENCE_CHECK_EVERY = 5
"""Reference mode: steps between samples of the object's motion while holding."""
HAND_CLOSING_AXIS = np.array([0.0, 1.0, 0.0])
"""The hand sits at the world origin, so world directions are hand directions."""
MIN_HOLD_STEPS = 6
"""Fast mode: the earliest step at which a direction may be accepted as holding (1/40 s, the
second check): by then a slip from rest has doubled its speed since the first check, which the
steadiness test below refuses; most holding directions end here."""
SETTLE_MARGIN = 0.5
"""Fast mode accepts a direction when even drifting on at its current speed to the end of the
hold the object would stay within this fraction of both thresholds."""
START_GAP = 0.002
"""Fast mode: each finger starts this far (m) outside the object on the grasp axis instead of
fully open, so closing takes a few steps; it still arrives at the closing speed."""
BULGE_TOLERANCE = 5e-4
"""How far (m) the collision parts may reach past a contact on the grasp axis before fast mode
starts the fingers START_GAP outside the parts instead of the contacts: less still leaves the
fingers 0.4 mm clear (a finger's inner face sits 1.1 mm inside its joint position). The exact
parts of boxes and ShapeNet-style reach at most 0.25 mm past."""
COLLISION_TOLERANCE = 5e-4
"""Penetration (m) above which the open gripper counts as colliding with the object."""
AWAY = (0.0, 0.0, 2.0)
"""Where the object waits, far from the hand, between grasps."""


@dataclass(frozen=True)
class Outcome:
    """Why a grasp was labelled as it was: the worst motion seen and the direction that failed."""

    stable: bool
    translation: float
    rotation_deg: float
    failed_direction: int
    lost_contact: bool


def perturbation_directions(axis: np.ndarray, n: int) -> np.ndarray:
    """n unit directions evenly spread in the plane perpendicular to `axis` [3]."""
    return perpendicular(np.tile(axis, (n, 1)), 2 * np.pi * np.arange(n) / n)


def _quat(rotation: np.ndarray) -> list[float]:
    """PyBullet quaternion (x, y, z, w) of a rotation matrix, by Shepperd's method in plain
    arithmetic (scipy's orthogonalises through BLAS, whose last bits differ between CPUs)."""
    r = rotation
    diag = (r[0, 0] + r[1, 1] + r[2, 2], r[0, 0], r[1, 1], r[2, 2])
    k = int(np.argmax(diag))
    if k == 0:
        q = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1], 1.0 + diag[0]])
    elif k == 1:
        q = np.array([1.0 + r[0, 0] - r[1, 1] - r[2, 2], r[0, 1] + r[1, 0], r[0, 2] + r[2, 0], r[2, 1] - r[1, 2]])
    elif k == 2:
        q = np.array([r[0, 1] + r[1, 0], 1.0 - r[0, 0] + r[1, 1] - r[2, 2], r[1, 2] + r[2, 1], r[0, 2] - r[2, 0]])
    else:
        q = np.array([r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], 1.0 - r[0, 0] - r[1, 1] + r[2, 2], r[1, 0] - r[0, 1]])
    return (q / math.sqrt(float((q * q).sum()))).tolist()


def _facets(geometry: Geometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The half-spaces n·p <= b of every collision part (Bullet collides each part as the hull
    of its vertices), stacked: normals [F, 3], offsets [F] and where each part starts [parts]."""
    equations = [ConvexHull(np.asarray(part.vertices, dtype=float)).equations for part in geometry.parts]
    starts = np.cumsum([0] + [len(e) for e in equations[:-1]])
    stacked = np.concatenate(equations)
    return stacked[:, :3], -stacked[:, 3], starts


def _settled(speeds: tuple[float, float], prev: tuple[float, float], moved: float, turned: float,
             remaining_s: float, max_translation: float, max_rotation_deg: float) -> bool:
    """Whether the object creeps steadily (not accelerating) and cannot reach a threshold.

    Soft contacts let a held object creep at a constant few mm/s; a slipping one accelerates.
    """
    (v, w), (v0, w0) = speeds, prev
    steady = v <= 1.1 * v0 + 1e-4 and w <= 1.1 * w0 + 1e-2
    return steady and (moved + v * remaining_s < SETTLE_MARGIN * max_translation
                       and turned + w * remaining_s < SETTLE_MARGIN * max_rotation_deg)


def _rotation_angle_deg(q1: tuple, q2: tuple) -> float:
    w = abs(sum(a * b for a, b in zip(q1, q2)))
    return math.degrees(2.0 * math.acos(min(1.0, w)))


class Labeller:
    """One PyBullet client that labels grasps of one object at a time.

    Usage: `load(geometry, dynamics)`, then `collides(grasps)` and `label(grasps)` as often as
    needed. Labels depend only on (object, grasp): every grasp starts from the same saved state.
    """

    def __init__(self, cfg: LabelConfig):
        self.cfg = cfg
        self._authors = cfg.protocol == "authors"
        self._max_rotation = cfg.max_rotation_deg if cfg.criterion == "translation_rotation" else np.inf
        self.client = pb.connect(pb.DIRECT)
        self._mesh_file: str | None = None
        self._body_in_object: tuple[np.ndarray, np.ndarray] | None = None
        self._facets: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.steps = 0
        """Simulation steps taken by gnp's protocol so far (`gnp bench sim` reads the cost of a
        label as steps times the cost of a step, which moves with the host)."""

    def close(self) -> None:
        if self.client >= 0:
            pb.disconnect(self.client)
            self.client = -1
        self._remove_mesh_file()

    def __enter__(self) -> Labeller:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _remove_mesh_file(self) -> None:
        if self._mesh_file and os.path.exists(self._mesh_file):
            os.remove(self._mesh_file)
        self._mesh_file = None

    def load(self, geometry: Geometry, dynamics: Dynamics) -> None:
        """Build the world for one object: the hand, and the object with these dynamics."""
        self._remove_mesh_file()
        rot, moments = (authors.inertia if self._authors else principal_frame)(geometry, dynamics)
        fd, path = tempfile.mkstemp(prefix="gnp-obj-", suffix=".obj")
        with os.fdopen(fd, "w") as f:
            offset = 1
            for i, part in enumerate(geometry.parts):
                verts = matmul(np.asarray(part.vertices) - dynamics.com, rot)
                f.write(f"o part{i}\n")
                f.writelines(f"v {x:.7f} {y:.7f} {z:.7f}\n" for x, y, z in verts)
                f.writelines(f"f {a} {b} {c}\n" for a, b, c in np.asarray(part.faces) + offset)
                offset += len(verts)
        self._mesh_file = path
        self._dynamics = dynamics
        self._moments = moments
        self._body_in_object = (rot, np.asarray(dynamics.com, dtype=float))
        fast = self.cfg.mode == "fast" and not self._authors
        self._facets = _facets(geometry) if fast else None  # only fast mode's start reads them
        self._build_world(self._solver_iterations)

    @property
    def _solver_iterations(self) -> int:
        return authors.SOLVER_ITERATIONS if self._authors else self.cfg.solver_iterations

    def _build_world(self, solver_iterations: int) -> None:
        c = self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=solver_iterations,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        pb.setGravity(0, 0, 0, physicsClientId=c)
        self.hand = pb.loadURDF(str(hand_urdf()), useFixedBase=True, physicsClientId=c)
        shape = pb.createCollisionShape(pb.GEOM_MESH, fileName=self._mesh_file, physicsClientId=c)
        self.body = pb.createMultiBody(self._dynamics.mass, shape, basePosition=AWAY,
                                       physicsClientId=c)
        body_dynamics = (authors.OBJECT_DYNAMICS if self._authors else
                         {"spinningFriction": 0.0, "linearDamping": 0.0, "angularDamping": 0.0})
        pb.changeDynamics(self.body, -1, lateralFriction=self._dynamics.friction,
                          rollingFriction=0.0, localInertiaDiagonal=self._moments.tolist(),
                          **body_dynamics, physicsClientId=c)
        for j in (0, 1):
            pb.setJointMotorControl2(self.hand, j, pb.VELOCITY_CONTROL, force=0, physicsClientId=c)
        if self._authors:
            authors.couple_fingers(c, self.hand)
        self._initial_state = pb.saveState(physicsClientId=c)

    def _place(self, grasps: Grasps, i: int, opening: float = FINGER_OPEN) -> None:
        """Restore the initial state, open each finger to `opening` and put the object at grasp
        i's pose.

        Collision detection runs once in the restored state, with the object far from the hand:
        `restoreState` keeps Bullet's contact manifolds (and their warm-start impulses) from the
        grasp before, and that pass drops them, so a label depends on its grasp alone."""
        c = self.client
        pb.restoreState(self._initial_state, physicsClientId=c)
        pb.performCollisionDetection(physicsClientId=c)
        hand_rot, hand_pos = hand_in_object(grasps.rotation()[i : i + 1], grasps.center[i : i + 1])
        r_wo = hand_rot[0].T
        t_wo = -matmul(r_wo, hand_pos[0])
        body_rot, body_pos = self._body_in_object
        pb.resetBasePositionAndOrientation(self.body, (matmul(r_wo, body_pos) + t_wo).tolist(),
                                           _quat(matmul(r_wo, body_rot)), physicsClientId=c)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for j in (0, 1):
            pb.resetJointState(self.hand, j, opening, 0.0, physicsClientId=c)

    def collides(self, grasps: Grasps) -> np.ndarray:
        """Whether the fully open gripper intersects the object at each grasp pose [n] bool."""
        out = np.zeros(len(grasps), dtype=bool)
        for i in range(len(grasps)):
            self._place(grasps, i)
            pb.performCollisionDetection(physicsClientId=self.client)
            pts = pb.getClosestPoints(self.hand, self.body, 0.0, physicsClientId=self.client)
            out[i] = any(p[8] < -COLLISION_TOLERANCE for p in pts)
        return out

    def _close(self, force: float, max_steps: int) -> None:
        c = self.client
        for j in (0, 1):
            pb.setJointMotorControl2(self.hand, j, pb.VELOCITY_CONTROL, targetVelocity=-CLOSE_SPEED,
                                     force=force, physicsClientId=c)
        still = 0
        for _ in range(max_steps):
            pb.stepSimulation(physicsClientId=c)
            self.steps += 1
            (_, v0, *_), (_, v1, *_) = pb.getJointStates(self.hand, (0, 1), physicsClientId=c)
            still = still + 1 if max(abs(v0), abs(v1)) < 1e-3 else 0
            if still >= SETTLE_STEPS:
                break

    def _in_contact(self) -> bool:
        c = self.client
        return all(pb.getContactPoints(self.hand, self.body, j, -1, physicsClientId=c) for j in (0, 1))

    def _hold(self, direction: np.ndarray, steps: int, start: tuple, early_exit: bool) -> tuple[float, float, bool]:
        """Apply the perturbation; returns (max translation, max rotation in degrees, lost contact)."""
        c, cfg = self.client, self.cfg
        pb.setGravity(*(cfg.acceleration * direction).tolist(), physicsClientId=c)
        max_t = max_r = 0.0
        p0, q0 = start
        prev_speeds = None
        every = CHECK_EVERY if early_exit else REFERENCE_CHECK_EVERY
        for k in range(1, steps + 1):
            pb.stepSimulation(physicsClientId=c)
            self.steps += 1
            if k % every and k != steps:
                continue
            pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=c)
            max_t = max(max_t, math.dist(pos, p0))
            max_r = max(max_r, _rotation_angle_deg(q0, orn))
            if not early_exit:
                continue
            if self._moved_too_far(max_t, max_r):
                break
            lin, ang = pb.getBaseVelocity(self.body, physicsClientId=c)
            speeds = (math.hypot(*lin), math.degrees(math.hypot(*ang)))
            if k >= MIN_HOLD_STEPS and prev_speeds is not None and _settled(
                    speeds, prev_speeds, max_t, max_r, (steps - k) * DT, cfg.max_translation,
                    self._max_rotation):
                break
            prev_speeds = speeds
        pb.setGravity(0, 0, 0, physicsClientId=c)
        return max_t, max_r, not self._in_contact()

    def _risk_order(self, directions: np.ndarray) -> np.ndarray:
        """Directions sorted by the torque their load puts on the grasp, largest first.

        The load of direction d is m·a·d at the CoM; its torque about the closing axis (the
        torsion that the finger pads resist by friction alone) is what makes a grasp away from
        the CoM fail, so the riskiest direction is tried first and a failing grasp exits early.
        Each direction starts from the same saved closed state (Bullet's contact cache, which
        `restoreState` leaves as the direction before left it, aside), so the order hardly
        changes a label; it is fixed, so labels are deterministic.
        """
        com, _ = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        lever = np.asarray(com) - np.array([0.0, 0.0, PAD_DEPTH])
        torque = np.cross(lever, directions)
        risk = np.abs(torque @ HAND_CLOSING_AXIS) + 0.1 * np.linalg.norm(torque, axis=1)
        return np.argsort(-risk, kind="stable")

    def _label_one(self, grasps: Grasps, i: int, reference: bool) -> Outcome:
        c, cfg = self.client, self.cfg
        close_steps = int(round(cfg.close_s / DT))
        hold_steps = int(round(cfg.hold_s / DT))
        force = float(grasps.force[i])
        directions = perturbation_directions(HAND_CLOSING_AXIS, cfg.n_directions)
        if reference:
            return self._label_reference(grasps, i, force, directions, close_steps, hold_steps)
        self._place(grasps, i, self.start_opening(grasps, i))
        self._close(force, close_steps)
        if not self._in_contact():
            return Outcome(False, 0.0, 0.0, 0, True)
        closed_state = pb.saveState(physicsClientId=c)
        start = pb.getBasePositionAndOrientation(self.body, physicsClientId=c)
        worst_t = worst_r = 0.0
        outcome = None
        for k, d in enumerate(self._risk_order(directions)):
            if k:
                pb.restoreState(closed_state, physicsClientId=c)
            t, r, lost = self._hold(directions[d], hold_steps, start, early_exit=True)
            worst_t, worst_r = max(worst_t, t), max(worst_r, r)
            if lost or self._moved_too_far(t, r):
                outcome = Outcome(False, worst_t, worst_r, int(d), lost)
                break
        pb.removeState(closed_state, physicsClientId=c)
        return outcome or Outcome(True, worst_t, worst_r, -1, False)

    def _label_reference(self, grasps: Grasps, i: int, force: float, directions: np.ndarray,
                         close_steps: int, hold_steps: int) -> Outcome:
        """Reference mode: from fully open, re-close before every direction, no early exit."""
        c = self.client
        worst_t = worst_r = 0.0
        failed, lost = -1, False
        for d, direction in enumerate(directions):
            self._place(grasps, i)
            self._close(force, close_steps)
            if not self._in_contact():
                failed, lost = d, True
                break
            start = pb.getBasePositionAndOrientation(self.body, physicsClientId=c)
            t, r, lost_d = self._hold(direction, hold_steps, start, early_exit=False)
            worst_t, worst_r = max(worst_t, t), max(worst_r, r)
            if (lost_d or self._moved_too_far(t, r)) and failed < 0:
                failed, lost = d, lost_d
        return Outcome(failed < 0, worst_t, worst_r, failed, lost)

    def _label_authors(self, grasps: Grasps, i: int) -> Outcome:
        """The authors' protocol (`gnp.sim.authors`): re-close from open for every direction and
        judge the end pose; stops at the first failing direction."""
        c = self.client
        force = float(grasps.force[i])
        hand_rot, hand_pos = hand_in_object(grasps.rotation()[i : i + 1], grasps.center[i : i + 1])
        directions = perturbation_directions(HAND_CLOSING_AXIS, authors.N_DIRECTIONS)
        worst_t = worst_r = 0.0
        for d, gravity in enumerate(authors.gravity_vectors(directions, hand_rot[0], hand_pos[0])):
            self._place(grasps, i)
            authors.close(c, self.hand, force)
            (p0, q0), (p1, q1) = authors.hold(c, self.hand, self.body, gravity, force)
            t, r = math.dist(p0, p1), _rotation_angle_deg(q0, q1)
            worst_t, worst_r = max(worst_t, t), max(worst_r, r)
            if t > authors.MAX_TRANSLATION:
                return Outcome(False, worst_t, worst_r, d, False)
        return Outcome(True, worst_t, worst_r, -1, False)

    def start_opening(self, grasps: Grasps, i: int) -> float:
        """Where fast mode starts each finger for grasp i (joint travel, m): START_GAP outside
        the contacts, or outside the collision parts where they reach past the contacts on the
        grasp axis by more than BULGE_TOLERANCE; fully open at most."""
        half = 0.5 * float(grasps.width[i])
        bulge = self._reach_on_axis(grasps.center[i], grasps.axis[i]) - half
        return min(FINGER_OPEN, half + START_GAP + (bulge if bulge > BULGE_TOLERANCE else 0.0))

    def _reach_on_axis(self, center: np.ndarray, axis: np.ndarray) -> float:
        """How far from `center` the collision parts reach along the line center + s·axis, on
        the farther side (m): half the width the closing fingers meet on the grasp axis. Parts
        the line meets only beyond the open fingers (another leg of a U) do not count.

        The width of a grasp is measured on the mesh, but Bullet collides the convex parts,
        and a decomposition's hulls (VHACD's, for the `meshes` family) bulge past the mesh:
        fingers started 2 mm outside the mesh would start inside the parts, and the
        penetration's recoil, not the grasp, would decide the label."""
        normals, offsets, starts = self._facets
        along = (normals * axis).sum(-1)
        room = offsets - (normals * center).sum(-1)
        parallel = np.abs(along) < 1e-12
        s = room / np.where(parallel, 1.0, along)
        hi = np.minimum.reduceat(np.where(~parallel & (along > 0), s, np.inf), starts)
        lo = np.maximum.reduceat(np.where(~parallel & (along < 0), s, -np.inf), starts)
        missed = np.logical_or.reduceat(parallel & (room < 0), starts)
        crossed = (lo <= hi) & ~missed
        ahead = crossed & (hi > 0) & (lo < FINGER_OPEN)
        behind = crossed & (lo < 0) & (hi > -FINGER_OPEN)
        return float(max(hi[ahead].max(initial=0.0), -lo[behind].min(initial=0.0)))

    def _moved_too_far(self, translation: float, rotation_deg: float) -> bool:
        return translation > self.cfg.max_translation or rotation_deg > self._max_rotation

    def label(self, grasps: Grasps) -> tuple[np.ndarray, list[Outcome]]:
        """Stability labels [n] (1 = stable) of grasps of the loaded object, with outcomes."""
        reference = self.cfg.mode == "reference"
        outcomes = []
        for i in range(len(grasps)):
            if self._authors:
                outcomes.append(self._label_authors(grasps, i))
            else:
                if reference:
                    self._build_world(self.cfg.reference_solver_iterations)
                outcomes.append(self._label_one(grasps, i, reference))
        if reference:
            self._build_world(self.cfg.solver_iterations)
        return np.array([o.stable for o in outcomes], dtype=np.int8), outcomes
