"""Optics of the PSVS as pure functions of a configuration (paper Sections II-IV; NumPy,
and Numba kernels for the per-point projection and reconstruction, :mod:`psvs_sim.jit`):
the complex image (eq. 1), mirror sizes (eqs. 2-4), minimum distance of common view
(eqs. 5-8), refraction in the beam splitter (eqs. 9-11), the configuration and its virtual
cameras, exact and pinhole point projection, and point reconstruction (eqs. 12-19)."""

from psvs_sim.optics.complex_image import blend
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.projection import VIEWS, Projection, mirrors_serve_image, project_exact, project_pinhole
from psvs_sim.optics.reconstruction import depth_error, reconstruct, vertical_disparity

__all__ = [
    "PSVSConfig",
    "Projection",
    "VIEWS",
    "blend",
    "depth_error",
    "mirrors_serve_image",
    "project_exact",
    "project_pinhole",
    "reconstruct",
    "vertical_disparity",
]
