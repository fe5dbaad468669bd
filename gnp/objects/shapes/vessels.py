"""Hollow vessels: a bowl and a mug with a D-shaped handle. Their walls are revolved profiles of
constant thickness, and their convex parts the wall bands of each angular section (exact), the
floor disc and the handle's merged tube segments."""

from __future__ import annotations

import numpy as np
import trimesh

from gnp.objects.geometry import Geometry
from gnp.objects.shapes.build import NEAR, WALL_SECTIONS, finish, hull, loft, merge_pieces, ring, tube_rings


def _vessel(
    r_floor: float, height: float, slant: float, fillet: float, wall: float, arc_steps: int
) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """An open vessel: flat floor, filleted corner, straight wall slanted `slant` rad outwards.

    The wall has constant thickness `wall` (the inner fillet is concentric) and a flat rim.
    Parts: the floor disc, plus each wall band swept over each angular section (exact), with
    neighbouring bands merged where that stays within `NEAR`; all sections are rotated copies.
    """
    centre = np.array([r_floor, fillet])
    phi = np.linspace(0.0, np.pi / 2 - slant, arc_steps + 1)
    direction = np.column_stack([np.sin(phi), -np.cos(phi)])
    rim = r_floor + fillet * np.cos(slant) + (height - fillet * (1 - np.sin(slant))) * np.tan(slant)
    outer = np.vstack([centre + fillet * direction, [rim, height]])
    inner = np.vstack([centre + (fillet - wall) * direction, [rim - wall / np.cos(slant), height]])
    profile = np.vstack([[0.0, 0.0], outer, inner[::-1], [0.0, wall]])
    mesh = loft([ring(r, z, WALL_SECTIONS) for r, z in profile])
    step = 2 * np.pi / WALL_SECTIONS
    c, s = np.cos([0.0, step]), np.sin([0.0, step])
    quads = [(outer[k], outer[k + 1], inner[k + 1], inner[k]) for k in range(len(outer) - 1)]
    bands = [np.array([[r * ci, r * si, z] for r, z in quad for ci, si in zip(c, s, strict=True)])
             for quad in quads]
    sector = merge_pieces(bands, NEAR)
    parts = [hull(np.concatenate([ring(r_floor, z, WALL_SECTIONS) for z in (0.0, wall)]))]
    for j in range(WALL_SECTIONS):
        rotation = trimesh.transformations.rotation_matrix(j * step, [0.0, 0.0, 1.0])
        parts += [part.copy().apply_transform(rotation) for part in sector]
    return mesh, parts


def make_bowl(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A bowl 3–7 cm high with 4–6 mm walls, up to ~27 cm across (graspable at the rim)."""
    wall = rng.uniform(0.004, 0.006)
    height = rng.uniform(0.03, 0.07)
    slant = np.radians(rng.uniform(15.0, 40.0))
    fillet = rng.uniform(max(2 * wall, 0.012), 0.025)
    r_floor = rng.uniform(0.02, 0.05)
    mesh, parts = _vessel(r_floor, height, slant, fillet, wall, 2)
    params = {"wall": wall, "height": height, "slant": slant, "fillet": fillet, "r_floor": r_floor}
    return finish("bowl", geometry_id, mesh, parts, params)


def _handle(
    x_top: float, x_bottom: float, x_out: float, z_mid: float, half_span: float, tube: float
) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """A D-shaped handle in the xz plane: straight stubs from x_top / x_bottom out to x_out,
    joined by a half circle of radius `half_span`; the tube has radius `tube`."""
    psi = np.linspace(0.0, np.pi, 9)
    zero = np.zeros_like(psi)
    arc = np.column_stack([x_out + half_span * np.sin(psi), zero, z_mid + half_span * np.cos(psi)])
    path = np.vstack([[x_top, 0.0, z_mid + half_span], arc, [x_bottom, 0.0, z_mid - half_span]])
    tangents = np.vstack([[1.0, 0.0, 0.0], np.column_stack([np.cos(psi), zero, -np.sin(psi)]),
                          [-1.0, 0.0, 0.0]])
    normals = np.column_stack([-tangents[:, 2], np.zeros(len(path)), tangents[:, 0]])
    binormals = np.tile([0.0, 1.0, 0.0], (len(path), 1))
    rings = tube_rings(path, normals, binormals, (tube, tube), 10)
    segments = [np.concatenate([rings[k], rings[k + 1]]) for k in range(len(rings) - 1)]
    return loft(rings), merge_pieces(segments, NEAR)


def make_mug(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A cup 5.6–7 cm across with 4–6 mm walls and a D-shaped handle on its side."""
    wall = rng.uniform(0.004, 0.006)
    r_rim = rng.uniform(0.028, 0.035)
    height = rng.uniform(0.07, 0.12)
    slant = np.radians(rng.uniform(0.0, 4.0))
    fillet = rng.uniform(wall + 0.002, 0.012)
    r_floor = (r_rim - fillet * np.cos(slant)
               - (height - fillet * (1 - np.sin(slant))) * np.tan(slant))
    cup, cup_parts = _vessel(r_floor, height, slant, fillet, wall, 2)
    tube = rng.uniform(0.005, 0.007)
    half_span = rng.uniform(0.02, min(0.035, (height - fillet - 2 * tube - 0.004) / 2))
    z_mid = rng.uniform(fillet + tube + half_span, height - tube - half_span - 0.003)
    # Each stub starts 1 mm outside the cavity (inner wall radius at the stub's top, where the
    # slanted wall is widest), so it ends inside the wall: the handle fuses without denting
    # the cavity.
    inner_wall_start = fillet - (fillet - wall) * np.sin(slant)

    def inner_radius(z: float) -> float:
        return r_floor + (fillet - wall) * np.cos(slant) + (z - inner_wall_start) * np.tan(slant)

    x_top = inner_radius(z_mid + half_span + tube) + 0.001
    x_bottom = inner_radius(z_mid - half_span + tube) + 0.001
    x_out = r_rim + rng.uniform(0.01, 0.02)
    handle, handle_parts = _handle(x_top, x_bottom, x_out, z_mid, half_span, tube)
    mesh = trimesh.boolean.union([cup, handle], engine="manifold")
    params = {"wall": wall, "r_rim": r_rim, "height": height, "slant": slant, "fillet": fillet,
              "tube": tube, "half_span": half_span, "z_handle": z_mid, "reach": x_out - r_rim}
    return finish("mug", geometry_id, mesh, cup_parts + handle_parts, params)
