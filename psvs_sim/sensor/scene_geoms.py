"""Editing the geom list of a built ``mujoco.MjvScene`` (between ``mjv_updateScene`` and
``mjr_render``): the bindings give each slot as a view, so a geom moves field by field."""

from __future__ import annotations

import mujoco
import numpy as np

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


def half_extent(geom, direction: np.ndarray):
    """Half the extent of a scene geom along the unit ``direction`` (its support about its
    centre; ``direction`` (3,) or (n, 3), giving a float or (n,) array): exact for boxes,
    spheres, ellipsoids, capsules and cylinders (whose drawn polygons lie inside them), the
    bounding sphere for other geoms with one (meshes); None for planes and decorations
    without one."""
    G = mujoco.mjtGeom
    along = np.abs(direction @ geom.mat.reshape(3, 3))  # |cos| between the direction and each geom axis
    size = geom.size
    if geom.type == G.mjGEOM_BOX:
        return along @ size
    if geom.type in (G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID):
        return np.linalg.norm(size * along, axis=-1)
    if geom.type == G.mjGEOM_CAPSULE:
        return size[0] + size[2] * along[..., 2]
    if geom.type == G.mjGEOM_CYLINDER:
        return size[0] * np.sqrt(np.maximum(0.0, 1.0 - along[..., 2] ** 2)) + size[2] * along[..., 2]
    if geom.type != G.mjGEOM_PLANE and geom.modelrbound > 0:
        return np.full(along.shape[:-1], float(geom.modelrbound)) if along.ndim > 1 else float(geom.modelrbound)
    return None
