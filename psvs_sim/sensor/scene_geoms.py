"""Editing the geom list of a built ``mujoco.MjvScene`` (between ``mjv_updateScene`` and
``mjr_render``): the bindings give each slot as a view, so a geom moves field by field;
and the geoms' supports (half extents along a direction), for what-may-hide tests."""

from __future__ import annotations

import mujoco
import numpy as np

from psvs_sim.jit import njit

GEOM_FIELDS = tuple(f for f in dir(mujoco.MjvGeom()) if not f.startswith("_"))


def copy_geom(src, dst) -> None:
    """Overwrite scene geom ``dst`` with every field of ``src``."""
    for field in GEOM_FIELDS:
        value = getattr(src, field)
        if isinstance(value, np.ndarray):
            getattr(dst, field)[...] = value
        else:
            setattr(dst, field, value)


def remove_geoms(scn: mujoco.MjvScene, geoms, gone) -> None:
    """Remove the slots in ``gone`` from the scene; the other geoms keep their order.
    ``geoms``: ``scn.geoms`` (the bindings build that tuple anew on every access)."""
    keep = [i for i in range(scn.ngeom) if i not in gone]
    first = next((slot for slot, i in enumerate(keep) if slot != i), len(keep))
    for slot, i in enumerate(keep[first:], start=first):
        copy_geom(geoms[i], geoms[slot])  # i >= slot: the source is not overwritten yet
    scn.ngeom = len(keep)


#: How a geom's support is computed (:func:`support_kind`, :func:`half_extent_along`).
SUPPORT_NONE, SUPPORT_BOX, SUPPORT_ELLIPSOID, SUPPORT_CAPSULE, SUPPORT_CYLINDER, SUPPORT_SPHERE_BOUND = -1, 0, 1, 2, 3, 4
_SUPPORT_OF_TYPE = {
    mujoco.mjtGeom.mjGEOM_BOX: SUPPORT_BOX,
    mujoco.mjtGeom.mjGEOM_SPHERE: SUPPORT_ELLIPSOID,
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: SUPPORT_ELLIPSOID,
    mujoco.mjtGeom.mjGEOM_CAPSULE: SUPPORT_CAPSULE,
    mujoco.mjtGeom.mjGEOM_CYLINDER: SUPPORT_CYLINDER,
}


def support_kind(geom) -> int:
    """The support a scene geom has for :func:`half_extent_along`: exact for boxes, spheres,
    ellipsoids, capsules and cylinders (whose drawn polygons lie inside them), the bounding
    sphere for other geoms with one (meshes), ``SUPPORT_NONE`` for planes and decorations
    without one."""
    kind = _SUPPORT_OF_TYPE.get(geom.type)
    if kind is not None:
        return kind
    return SUPPORT_SPHERE_BOUND if geom.type != mujoco.mjtGeom.mjGEOM_PLANE and geom.modelrbound > 0 else SUPPORT_NONE


@njit
def half_extent_along(kind, size, bound, axes, direction):
    """Half the extent (the support about its centre) along the unit ``direction`` (3,) of a
    geom with support ``kind`` (not ``SUPPORT_NONE``), ``size`` (3,), bounding radius
    ``bound`` and ``axes`` (3, 3) (its frame's columns in the world, ``geom.mat``)."""
    a0 = abs(direction[0] * axes[0, 0] + direction[1] * axes[1, 0] + direction[2] * axes[2, 0])
    a1 = abs(direction[0] * axes[0, 1] + direction[1] * axes[1, 1] + direction[2] * axes[2, 1])
    a2 = abs(direction[0] * axes[0, 2] + direction[1] * axes[1, 2] + direction[2] * axes[2, 2])
    if kind == SUPPORT_BOX:
        return a0 * size[0] + a1 * size[1] + a2 * size[2]
    if kind == SUPPORT_ELLIPSOID:
        return np.sqrt((size[0] * a0) ** 2 + (size[1] * a1) ** 2 + (size[2] * a2) ** 2)
    if kind == SUPPORT_CAPSULE:
        return size[0] + size[2] * a2
    if kind == SUPPORT_CYLINDER:
        return size[0] * np.sqrt(max(0.0, 1.0 - a2 * a2)) + size[2] * a2
    return bound


def geom_supports(geoms) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(kinds (n,), sizes (n, 3), bounds (n,), axes (n, 3, 3))`` of scene geoms: per geom,
    the arguments of :func:`half_extent_along`."""
    return (np.array([support_kind(g) for g in geoms], np.int64), np.array([g.size for g in geoms], float).reshape(-1, 3),
            np.array([g.modelrbound for g in geoms], float), np.array([g.mat for g in geoms], float).reshape(-1, 3, 3))


def half_extent(geom, direction: np.ndarray) -> float | None:
    """Half the extent of a scene geom along the unit ``direction`` (3,) (its support about
    its centre, :func:`half_extent_along`); None for planes and decorations without a
    bounding sphere."""
    kinds, sizes, bounds, axes = geom_supports([geom])
    if kinds[0] == SUPPORT_NONE:
        return None
    return half_extent_along(kinds[0], sizes[0], bounds[0], axes[0], np.asarray(direction, float))
