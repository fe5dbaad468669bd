"""The ShapeNet-style family (docs/design.md §1): procedurally generated household-like shapes.

ShapeNet cannot be downloaded here, so each kind in `ALL_SHAPES` has a generator with random
parameters, drawn in metres so that every shape fits the Panda gripper somewhere (one extent
under 7 cm, no graspable width under ~1 cm) and stays within `MAX_DIMENSION`. Meshes are built
directly as closed polyhedra (watertight by construction, a few hundred to ~1300 faces) and the
convex collision parts come from the construction itself: frustum slices of revolved solids,
angular sectors of hollow walls, ring segments of tori and tubes, the boxes of a union, prisms of
an extruded polygon. Neighbouring pieces are merged while their hull adds at most `_NEAR` volume,
so the parts stay few and (almost) exact.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import trimesh

from gnp.config import ALL_SHAPES
from gnp.objects.geometry import Geometry, GeometryError, check_geometry

FAMILY = "shapenet_style"

_SOLID_SECTIONS = 32
"""Angular resolution of solids of revolution."""
_WALL_SECTIONS = 20
"""Angular resolution of hollow walls: each section is its own convex part, so kept lower."""
_EXACT = 1e-6
"""Relative hull-volume excess treated as zero (merging only where the union is convex)."""
_NEAR = 0.02
"""Relative hull-volume excess accepted when merging neighbouring convex pieces."""


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def _closed_mesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """A mesh from consistently wound faces, flipped if needed so that normals point outwards."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _merge_pieces(pieces: Sequence[np.ndarray], tol: float) -> list[trimesh.Trimesh]:
    """Greedily merge consecutive convex pieces (given by their points) into hulls.

    A run of pieces becomes one hull while that hull exceeds the pieces' summed volume by at
    most `tol` (relative): exact unions for tol ≈ 0, slightly inflated ones otherwise.
    """
    volumes = [_hull(p).volume for p in pieces]
    parts: list[trimesh.Trimesh] = []
    start = 0
    while start < len(pieces):
        end = start + 1
        best = _hull(pieces[start])
        while end < len(pieces):
            candidate = _hull(np.concatenate(pieces[start : end + 1]))
            if candidate.volume > (1 + tol) * sum(volumes[start : end + 1]):
                break
            best, end = candidate, end + 1
        parts.append(best)
        start = end
    return parts


def _ring(r: float, z: float, sections: int) -> np.ndarray:
    """The points of one profile point (r, z) revolved about the z axis (one point on the axis)."""
    if r <= 0:
        return np.array([[0.0, 0.0, z]])
    theta = 2 * np.pi * np.arange(sections) / sections
    return np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full(sections, z)])


def _loft(rings: Sequence[np.ndarray], closed: bool = False) -> trimesh.Trimesh:
    """Closed surface through consecutive rings (equal point counts, or single points at the ends).

    With `closed`, the last ring connects back to the first (a torus); otherwise single-point
    rings close the ends as fans, and full end rings get a fan to their centroid.
    """
    rings = list(rings)
    if not closed:
        if len(rings[0]) > 1:
            rings.insert(0, rings[0].mean(axis=0, keepdims=True))
        if len(rings[-1]) > 1:
            rings.append(rings[-1].mean(axis=0, keepdims=True))
    offsets = np.cumsum([0] + [len(r) for r in rings])
    faces = []
    pairs = list(zip(range(len(rings) - 1), range(1, len(rings)), strict=True))
    if closed:
        pairs.append((len(rings) - 1, 0))
    for a, b in pairs:
        ia = offsets[a] + np.arange(len(rings[a]))
        ib = offsets[b] + np.arange(len(rings[b]))
        if len(ia) == 1:
            faces += [[ia[0], ib[(j + 1) % len(ib)], ib[j]] for j in range(len(ib))]
        elif len(ib) == 1:
            faces += [[ia[j], ia[(j + 1) % len(ia)], ib[0]] for j in range(len(ia))]
        else:
            n = len(ia)
            for j in range(n):
                k = (j + 1) % n
                faces += [[ia[j], ia[k], ib[k]], [ia[j], ib[k], ib[j]]]
    return _closed_mesh(np.concatenate(rings), np.asarray(faces))


def _revolved_solid(
    radii: np.ndarray, zs: np.ndarray
) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """Solid of revolution of r(z) (z strictly increasing, r ≥ 0) with flat end caps.

    Parts are the frustum slices between consecutive levels, merged where nearly convex.
    """
    rings = [_ring(r, z, _SOLID_SECTIONS) for r, z in zip(radii, zs, strict=True)]
    slices = [np.concatenate([rings[k], rings[k + 1]]) for k in range(len(rings) - 1)]
    return _loft(rings), _merge_pieces(slices, _NEAR)


def _finish(
    kind: str,
    geometry_id: str,
    mesh: trimesh.Trimesh,
    parts: Sequence[trimesh.Trimesh],
    params: dict[str, float | str],
) -> Geometry:
    """Centre mesh and parts on the bounding-box centre, validate and wrap as a `Geometry`.

    A shape that came out convex (e.g. an extruded polygon that happens to be) gets one part.
    """
    shift = -mesh.bounds.mean(axis=0)
    mesh.apply_translation(shift)
    if len(parts) > 1 and mesh.volume >= (1 - _EXACT) * mesh.convex_hull.volume:
        parts = [_hull(mesh.vertices)]
    else:
        for part in parts:
            part.apply_translation(shift)
    check_geometry(mesh, geometry_id)
    if mesh.body_count != 1:
        raise GeometryError(f"{geometry_id}: {kind} came out in {mesh.body_count} pieces")
    return Geometry(
        geometry_id=geometry_id,
        family=FAMILY,
        mesh=mesh,
        parts=tuple(parts),
        meta={"kind": kind, "params": {k: v if isinstance(v, str) else float(v)
                                       for k, v in params.items()}},
    )


def make_cylinder(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A tall cylinder (grasped across its diameter) or, one time in four, a flat disc."""
    if rng.random() < 0.75:
        radius, height = rng.uniform(0.01, 0.035), rng.uniform(0.03, 0.25)
    else:
        radius, height = rng.uniform(0.035, 0.10), rng.uniform(0.015, 0.06)
    mesh, parts = _revolved_solid(np.array([radius, radius]), np.array([0.0, height]))
    return _finish("cylinder", geometry_id, mesh, parts, {"radius": radius, "height": height})


def make_cone(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A cone frustum; a top radius under 2 mm becomes a true apex."""
    r_bottom = rng.uniform(0.015, 0.035)
    r_top = r_bottom * rng.uniform(0.0, 0.7)
    r_top = 0.0 if r_top < 0.002 else r_top
    height = rng.uniform(0.04, 0.20)
    mesh, parts = _revolved_solid(np.array([r_bottom, r_top]), np.array([0.0, height]))
    params = {"r_bottom": r_bottom, "r_top": r_top, "height": height}
    return _finish("cone", geometry_id, mesh, parts, params)


def make_hourglass(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """Two flared ends joined at a narrower waist, r = r_w + (r_end − r_w)|u|^p."""
    r_bottom, r_top = rng.uniform(0.018, 0.035, size=2)
    r_waist = max(0.005, min(r_bottom, r_top) * rng.uniform(0.3, 0.75))
    height = rng.uniform(0.06, 0.22)
    waist_at = rng.uniform(0.35, 0.65) * height
    power = rng.uniform(1.5, 3.0)
    zs = np.linspace(0.0, height, 17)
    u = np.where(zs < waist_at, (waist_at - zs) / waist_at, (zs - waist_at) / (height - waist_at))
    ends = np.where(zs < waist_at, r_bottom, r_top)
    radii = r_waist + (ends - r_waist) * u**power
    mesh, parts = _revolved_solid(radii, zs)
    params = {"r_bottom": r_bottom, "r_top": r_top, "r_waist": r_waist, "height": height,
              "waist_at": waist_at, "power": power}
    return _finish("hourglass", geometry_id, mesh, parts, params)


def make_bottle(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A bevelled cylindrical body, a cosine shoulder and a narrow neck."""
    r_body = rng.uniform(0.02, 0.035)
    h_body = rng.uniform(0.06, 0.15)
    r_neck = rng.uniform(0.006, 0.45 * r_body)
    h_shoulder = rng.uniform(0.015, 0.045)
    h_neck = rng.uniform(0.015, 0.05)
    bevel = rng.uniform(0.002, 0.006)
    s = np.linspace(0.0, 1.0, 7)[1:]
    radii = np.concatenate([
        [r_body - bevel, r_body, r_body],
        r_neck + (r_body - r_neck) * (1 + np.cos(np.pi * s)) / 2,
        [r_neck],
    ])
    zs = np.concatenate([
        [0.0, bevel, h_body], h_body + h_shoulder * s, [h_body + h_shoulder + h_neck],
    ])
    mesh, parts = _revolved_solid(radii, zs)
    params = {"r_body": r_body, "h_body": h_body, "r_neck": r_neck, "h_shoulder": h_shoulder,
              "h_neck": h_neck, "bevel": bevel}
    return _finish("bottle", geometry_id, mesh, parts, params)


def make_capsule(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A cylinder with hemispherical ends (convex: one part)."""
    radius = rng.uniform(0.01, 0.035)
    length = rng.uniform(0.01, 0.20)
    phi = np.linspace(0.0, np.pi / 2, 7)
    radii = np.concatenate([radius * np.sin(phi), radius * np.sin(phi[::-1])])
    zs = np.concatenate([-length / 2 - radius * np.cos(phi),
                         length / 2 + radius * np.cos(phi[::-1])])
    mesh, parts = _revolved_solid(radii, zs)
    return _finish("capsule", geometry_id, mesh, parts, {"radius": radius, "length": length})


def make_ellipsoid(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """An ellipsoid with three different semi-axes in random axis order (convex: one part).

    The middle semi-axis stays under 4 cm: behind the finger pads the palm leaves about 3.7 cm,
    so a wider pebble would have almost no collision-free grasp across its thin axis.
    """
    a = rng.uniform(0.0075, 0.035)
    b = rng.uniform(a, 0.04)
    c = rng.uniform(b, 0.12)
    axes = rng.permutation([a, b, c])
    sphere = trimesh.creation.icosphere(subdivisions=3)
    mesh = _closed_mesh(sphere.vertices * axes, sphere.faces)
    params = {"a_x": axes[0], "a_y": axes[1], "a_z": axes[2]}
    return _finish("ellipsoid", geometry_id, mesh, [_hull(mesh.vertices)], params)


def _tube_rings(
    path: np.ndarray,
    normals: np.ndarray,
    binormals: np.ndarray,
    radii: tuple[float, float],
    count: int,
) -> list[np.ndarray]:
    """Elliptic cross-sections (semi-axes along normal and binormal) at each point of a path."""
    phi = 2 * np.pi * np.arange(count) / count
    ca, sb = radii[0] * np.cos(phi), radii[1] * np.sin(phi)
    return [p + np.outer(ca, n) + np.outer(sb, b)
            for p, n, b in zip(path, normals, binormals, strict=True)]


def make_torus(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A ring with an elliptic tube section; parts are merged ring segments."""
    r_radial = rng.uniform(0.006, 0.02)
    r_vertical = float(np.clip(r_radial * rng.uniform(0.7, 1.4), 0.006, 0.025))
    major = r_radial + rng.uniform(0.015, 0.09)
    theta = 2 * np.pi * np.arange(24) / 24
    radial = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)])
    up = np.tile([0.0, 0.0, 1.0], (len(theta), 1))
    rings = _tube_rings(major * radial, radial, up, (r_radial, r_vertical), 12)
    segments = [np.concatenate([rings[k], rings[(k + 1) % len(rings)]]) for k in range(len(rings))]
    params = {"major": major, "r_radial": r_radial, "r_vertical": r_vertical}
    parts = _merge_pieces(segments, _NEAR)
    return _finish("torus", geometry_id, _loft(rings, closed=True), parts, params)


def _box(lo: Sequence[float], hi: Sequence[float]) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = trimesh.transformations.translation_matrix((lo + hi) / 2)
    return trimesh.creation.box(extents=hi - lo, transform=centre)


def make_box_union(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """An L, T, U or handle (plate with a grip on two posts) made of face-sharing boxes.

    The boxes partition the solid, so they are exact convex parts of the union.
    """
    style = ("L", "T", "U", "handle")[int(rng.integers(4))]
    w = rng.uniform(0.015, 0.04)
    d = rng.uniform(0.015, 0.05)
    a = rng.uniform(0.08, 0.20)
    b = rng.uniform(0.06, 0.20)
    z = (-d / 2, d / 2)
    params: dict[str, float | str] = {"style": style, "width": w, "depth": d, "a": a, "b": b}
    if style == "L":
        boxes = [_box([0, 0, z[0]], [a, w, z[1]]), _box([0, w, z[0]], [w, b, z[1]])]
    elif style == "T":
        w_bar = rng.uniform(0.015, 0.04)
        params["w_bar"] = w_bar
        boxes = [_box([0, b - w_bar, z[0]], [a, b, z[1]]),
                 _box([(a - w) / 2, 0, z[0]], [(a + w) / 2, b - w_bar, z[1]])]
    elif style == "U":
        w_arm = rng.uniform(0.015, min(0.04, (a - 0.02) / 2))
        params["w_arm"] = w_arm
        boxes = [_box([0, 0, z[0]], [a, w, z[1]]), _box([0, w, z[0]], [w_arm, b, z[1]]),
                 _box([a - w_arm, w, z[0]], [a, b, z[1]])]
    else:
        plate_t, plate_d = rng.uniform(0.01, 0.025), rng.uniform(max(d, 0.03), 0.07)
        clearance, margin = rng.uniform(0.02, 0.04), rng.uniform(0.0, 0.02)
        a = max(a, 2 * (w + margin) + 0.02)  # at least 2 cm between the posts
        params.update(a=a, plate_t=plate_t, plate_d=plate_d, clearance=clearance, margin=margin)
        y = (-d / 2, d / 2)
        top = plate_t + clearance
        boxes = [_box([0, -plate_d / 2, 0], [a, plate_d / 2, plate_t]),
                 _box([margin, y[0], plate_t], [margin + w, y[1], top]),
                 _box([a - margin - w, y[0], plate_t], [a - margin, y[1], top]),
                 _box([margin, y[0], top], [a - margin, y[1], top + w])]
    mesh = trimesh.boolean.union(boxes, engine="manifold")
    return _finish("box_union", geometry_id, mesh, boxes, params)


def _star_polygon(rng: np.random.Generator) -> np.ndarray:
    """A random simple polygon, star-shaped about the origin (CCW vertices, angle gaps < 0.9π)."""
    n = int(rng.integers(5, 10))
    while True:
        gaps = rng.dirichlet(np.full(n, 3.0)) * 2 * np.pi
        if gaps.max() < 0.9 * np.pi and gaps.min() > 0.15:
            break
    theta = rng.uniform(0, 2 * np.pi) + np.cumsum(gaps)
    radii = rng.uniform(0.03, 0.10) * rng.uniform(0.35, 1.0, size=n)
    return np.column_stack([radii * np.cos(theta), radii * np.sin(theta)])


def make_extrusion(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A random star-shaped polygon extruded by 1.5–6 cm (graspable across its faces).

    The polygon is fanned from the origin (inside its kernel); parts are fan prisms merged
    into the largest convex runs.
    """
    polygon = _star_polygon(rng)
    height = rng.uniform(0.015, 0.06)
    bottom = np.column_stack([polygon, np.full(len(polygon), -height / 2)])
    top = bottom + [0.0, 0.0, height]
    caps = np.array([[[0.0, 0.0, -height / 2]], [[0.0, 0.0, height / 2]]])
    mesh = _loft([caps[0], bottom, top, caps[1]])
    n = len(polygon)
    prisms = [np.concatenate([bottom[[k, (k + 1) % n]], top[[k, (k + 1) % n]],
                              caps[:, 0]]) for k in range(n)]
    params = {"vertices": float(n), "height": height}
    return _finish("extrusion", geometry_id, mesh, _merge_pieces(prisms, _EXACT), params)


def make_convex_hull(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """The hull of 8–24 random points, stretched to random extents (one under 6 cm)."""
    points = rng.uniform(-0.5, 0.5, size=(int(rng.integers(8, 25)), 3))
    extents = np.array([rng.uniform(0.015, 0.06), rng.uniform(0.03, 0.20), rng.uniform(0.03, 0.20)])
    extents = rng.permutation(extents)
    hull = _hull(points)
    mesh = _hull(hull.vertices / hull.extents * extents)
    params = {"points": float(len(points)), "e_x": extents[0], "e_y": extents[1], "e_z": extents[2]}
    return _finish("convex_hull", geometry_id, mesh, [mesh.copy()], params)


def _vessel(
    r_floor: float, height: float, slant: float, fillet: float, wall: float, arc_steps: int
) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """An open vessel: flat floor, filleted corner, straight wall slanted `slant` rad outwards.

    The wall has constant thickness `wall` (the inner fillet is concentric) and a flat rim.
    Parts: the floor disc, plus each wall band swept over each angular section (exact), with
    neighbouring bands merged where that stays within `_NEAR`; all sections are rotated copies.
    """
    centre = np.array([r_floor, fillet])
    phi = np.linspace(0.0, np.pi / 2 - slant, arc_steps + 1)
    direction = np.column_stack([np.sin(phi), -np.cos(phi)])
    rim = r_floor + fillet * np.cos(slant) + (height - fillet * (1 - np.sin(slant))) * np.tan(slant)
    outer = np.vstack([centre + fillet * direction, [rim, height]])
    inner = np.vstack([centre + (fillet - wall) * direction, [rim - wall / np.cos(slant), height]])
    profile = np.vstack([[0.0, 0.0], outer, inner[::-1], [0.0, wall]])
    mesh = _loft([_ring(r, z, _WALL_SECTIONS) for r, z in profile])
    step = 2 * np.pi / _WALL_SECTIONS
    c, s = np.cos([0.0, step]), np.sin([0.0, step])
    quads = [(outer[k], outer[k + 1], inner[k + 1], inner[k]) for k in range(len(outer) - 1)]
    bands = [np.array([[r * ci, r * si, z] for r, z in quad for ci, si in zip(c, s, strict=True)])
             for quad in quads]
    sector = _merge_pieces(bands, _NEAR)
    parts = [_hull(np.concatenate([_ring(r_floor, z, _WALL_SECTIONS) for z in (0.0, wall)]))]
    for j in range(_WALL_SECTIONS):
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
    return _finish("bowl", geometry_id, mesh, parts, params)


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
    rings = _tube_rings(path, normals, binormals, (tube, tube), 10)
    segments = [np.concatenate([rings[k], rings[k + 1]]) for k in range(len(rings) - 1)]
    return _loft(rings), _merge_pieces(segments, _NEAR)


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
    return _finish("mug", geometry_id, mesh, cup_parts + handle_parts, params)


SHAPE_GENERATORS: dict[str, Callable[[str, np.random.Generator], Geometry]] = {
    "cylinder": make_cylinder,
    "cone": make_cone,
    "hourglass": make_hourglass,
    "bottle": make_bottle,
    "bowl": make_bowl,
    "capsule": make_capsule,
    "ellipsoid": make_ellipsoid,
    "torus": make_torus,
    "box_union": make_box_union,
    "extrusion": make_extrusion,
    "convex_hull": make_convex_hull,
    "mug": make_mug,
}


def sample_shape(kind: str, geometry_id: str, rng: np.random.Generator) -> Geometry:
    """One random shape of the given kind (see `SHAPE_GENERATORS`)."""
    try:
        generator = SHAPE_GENERATORS[kind]
    except KeyError:
        known = ", ".join(ALL_SHAPES)
        raise ValueError(f"unknown shape kind {kind!r}; known kinds: {known}") from None
    return generator(geometry_id, rng)
