"""Closed solids other than revolved ones and vessels: an ellipsoid and the hull of random points
(convex: one part), a torus (merged ring segments), a union of boxes (the boxes) and an extruded
star-shaped polygon (merged fan prisms)."""

from __future__ import annotations

import numpy as np
import trimesh

from gnp.objects.geometry import Geometry
from gnp.objects.shapes.build import (
    EXACT,
    NEAR,
    box,
    closed_mesh,
    finish,
    hull,
    loft,
    merge_pieces,
    tube_rings,
)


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
    mesh = closed_mesh(sphere.vertices * axes, sphere.faces)
    params = {"a_x": axes[0], "a_y": axes[1], "a_z": axes[2]}
    return finish("ellipsoid", geometry_id, mesh, [hull(mesh.vertices)], params)


def make_torus(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A ring with an elliptic tube section; parts are merged ring segments."""
    r_radial = rng.uniform(0.006, 0.02)
    r_vertical = float(np.clip(r_radial * rng.uniform(0.7, 1.4), 0.006, 0.025))
    major = r_radial + rng.uniform(0.015, 0.09)
    theta = 2 * np.pi * np.arange(24) / 24
    radial = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)])
    up = np.tile([0.0, 0.0, 1.0], (len(theta), 1))
    rings = tube_rings(major * radial, radial, up, (r_radial, r_vertical), 12)
    segments = [np.concatenate([rings[k], rings[(k + 1) % len(rings)]]) for k in range(len(rings))]
    params = {"major": major, "r_radial": r_radial, "r_vertical": r_vertical}
    parts = merge_pieces(segments, NEAR)
    return finish("torus", geometry_id, loft(rings, closed=True), parts, params)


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
        boxes = [box([0, 0, z[0]], [a, w, z[1]]), box([0, w, z[0]], [w, b, z[1]])]
    elif style == "T":
        w_bar = rng.uniform(0.015, 0.04)
        params["w_bar"] = w_bar
        boxes = [box([0, b - w_bar, z[0]], [a, b, z[1]]),
                 box([(a - w) / 2, 0, z[0]], [(a + w) / 2, b - w_bar, z[1]])]
    elif style == "U":
        w_arm = rng.uniform(0.015, min(0.04, (a - 0.02) / 2))
        params["w_arm"] = w_arm
        boxes = [box([0, 0, z[0]], [a, w, z[1]]), box([0, w, z[0]], [w_arm, b, z[1]]),
                 box([a - w_arm, w, z[0]], [a, b, z[1]])]
    else:
        plate_t, plate_d = rng.uniform(0.01, 0.025), rng.uniform(max(d, 0.03), 0.07)
        clearance, margin = rng.uniform(0.02, 0.04), rng.uniform(0.0, 0.02)
        a = max(a, 2 * (w + margin) + 0.02)  # at least 2 cm between the posts
        params.update(a=a, plate_t=plate_t, plate_d=plate_d, clearance=clearance, margin=margin)
        y = (-d / 2, d / 2)
        top = plate_t + clearance
        boxes = [box([0, -plate_d / 2, 0], [a, plate_d / 2, plate_t]),
                 box([margin, y[0], plate_t], [margin + w, y[1], top]),
                 box([a - margin - w, y[0], plate_t], [a - margin, y[1], top]),
                 box([margin, y[0], top], [a - margin, y[1], top + w])]
    mesh = trimesh.boolean.union(boxes, engine="manifold")
    return finish("box_union", geometry_id, mesh, boxes, params)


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
    mesh = loft([caps[0], bottom, top, caps[1]])
    n = len(polygon)
    prisms = [np.concatenate([bottom[[k, (k + 1) % n]], top[[k, (k + 1) % n]],
                              caps[:, 0]]) for k in range(n)]
    params = {"vertices": float(n), "height": height}
    return finish("extrusion", geometry_id, mesh, merge_pieces(prisms, EXACT), params)


def make_convex_hull(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """The hull of 8–24 random points, stretched to random extents (one under 6 cm)."""
    points = rng.uniform(-0.5, 0.5, size=(int(rng.integers(8, 25)), 3))
    extents = np.array([rng.uniform(0.015, 0.06), rng.uniform(0.03, 0.20), rng.uniform(0.03, 0.20)])
    extents = rng.permutation(extents)
    raw = hull(points)
    mesh = hull(raw.vertices / raw.extents * extents)
    params = {"points": float(len(points)), "e_x": extents[0], "e_y": extents[1], "e_z": extents[2]}
    return finish("convex_hull", geometry_id, mesh, [mesh.copy()], params)
