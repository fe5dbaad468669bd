"""Solids of revolution: cylinder (or disc), cone, hourglass, bottle and capsule; their convex
parts are the frustum slices between consecutive profile levels, merged while nearly convex."""

from __future__ import annotations

import numpy as np

from gnp.objects.geometry import Geometry
from gnp.objects.shapes.build import finish, revolved_solid


def make_cylinder(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A tall cylinder (grasped across its diameter) or, one time in four, a flat disc."""
    if rng.random() < 0.75:
        radius, height = rng.uniform(0.01, 0.035), rng.uniform(0.03, 0.25)
    else:
        radius, height = rng.uniform(0.035, 0.10), rng.uniform(0.015, 0.06)
    mesh, parts = revolved_solid(np.array([radius, radius]), np.array([0.0, height]))
    return finish("cylinder", geometry_id, mesh, parts, {"radius": radius, "height": height})


def make_cone(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A cone frustum; a top radius under 2 mm becomes a true apex."""
    r_bottom = rng.uniform(0.015, 0.035)
    r_top = r_bottom * rng.uniform(0.0, 0.7)
    r_top = 0.0 if r_top < 0.002 else r_top
    height = rng.uniform(0.04, 0.20)
    mesh, parts = revolved_solid(np.array([r_bottom, r_top]), np.array([0.0, height]))
    params = {"r_bottom": r_bottom, "r_top": r_top, "height": height}
    return finish("cone", geometry_id, mesh, parts, params)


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
    mesh, parts = revolved_solid(radii, zs)
    params = {"r_bottom": r_bottom, "r_top": r_top, "r_waist": r_waist, "height": height,
              "waist_at": waist_at, "power": power}
    return finish("hourglass", geometry_id, mesh, parts, params)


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
    mesh, parts = revolved_solid(radii, zs)
    params = {"r_body": r_body, "h_body": h_body, "r_neck": r_neck, "h_shoulder": h_shoulder,
              "h_neck": h_neck, "bevel": bevel}
    return finish("bottle", geometry_id, mesh, parts, params)


def make_capsule(geometry_id: str, rng: np.random.Generator) -> Geometry:
    """A cylinder with hemispherical ends (convex: one part)."""
    radius = rng.uniform(0.01, 0.035)
    length = rng.uniform(0.01, 0.20)
    phi = np.linspace(0.0, np.pi / 2, 7)
    radii = np.concatenate([radius * np.sin(phi), radius * np.sin(phi[::-1])])
    zs = np.concatenate([-length / 2 - radius * np.cos(phi),
                         length / 2 + radius * np.cos(phi[::-1])])
    mesh, parts = revolved_solid(radii, zs)
    return finish("capsule", geometry_id, mesh, parts, {"radius": radius, "length": length})
