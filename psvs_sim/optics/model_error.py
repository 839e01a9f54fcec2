"""The error of the pinhole model of the PSVS: points are projected exactly (Snell's law
through the plate) and reconstructed with the paper's equations and the config's virtual
centres. With a plate of zero thickness the model is exact; with a real plate the
remaining error is the astigmatism of the tilted plate, which no single optical centre
removes.

``python -m psvs_sim.optics.model_error [--plot FILE.png]`` prints the table for both
construction cases and both centre models (JSON, millimetres) and optionally plots it.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from matplotlib.figure import Figure

from psvs_sim.fileio import atomic_write_figure, to_json
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.optics.projection import project_exact, project_pinhole
from psvs_sim.optics.reconstruction import reconstruct

DEFAULT_DEPTHS_M = tuple(np.round(np.arange(0.4, 1.3001, 0.1), 3))


def common_view_grid(config: PSVSConfig, z: float, n: int = 9) -> np.ndarray:
    """(n*n, 3) points at depth z spread over the part of the plane seen by both views
    (the x range shared by the two virtual cameras, 90 % of it; y over 90 % of the height)."""
    o1, o2 = config.centres_m["left"], config.centres_m["right"]
    tan_x = (config.width_px / 2) / config.f_px
    tan_y = (config.height_px / 2) / config.f_px
    x_lo, x_hi = o2[0] - tan_x * (z - o2[2]), o1[0] + tan_x * (z - o1[2])
    mid, half = (x_lo + x_hi) / 2, 0.45 * (x_hi - x_lo)
    hy = 0.9 * tan_y * (z - o1[2])
    gx, gy = np.meshgrid(np.linspace(mid - half, mid + half, n), np.linspace(-hy, hy, n))
    return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])


def pinhole_model_error(config: PSVSConfig, depths_m=DEFAULT_DEPTHS_M, n: int = 9) -> list[dict]:
    """Per depth: the largest 3-D error, the largest and RMS depth error (m) of exact
    projection followed by :func:`reconstruct`, and the largest pixel difference between
    the exact and the pinhole projection of the right view, over :func:`common_view_grid`."""
    rows = []
    for z in depths_m:
        pts = common_view_grid(config, float(z), n)
        ex = project_exact(config, pts)
        keep = ex.visible.all(axis=0)
        rec = reconstruct(config, ex.uv[0, keep], ex.uv[1, keep])
        err = rec - pts[keep]
        px = np.abs(ex.uv[1, keep] - project_pinhole(config, pts[keep]).uv[1]).max()
        rows.append({
            "z_m": float(z),
            "points": int(keep.sum()),
            "max_error_m": float(np.linalg.norm(err, axis=1).max()),
            "max_depth_error_m": float(np.abs(err[:, 2]).max()),
            "rms_depth_error_m": float(np.sqrt(np.mean(err[:, 2] ** 2))),
            "max_right_px": float(px),
        })
    return rows


def _table_mm(config: PSVSConfig) -> list[dict]:
    return [
        {"z_mm": r["z_m"] * 1e3, "max_error_mm": r["max_error_m"] * 1e3, "max_depth_error_mm": r["max_depth_error_m"] * 1e3,
         "rms_depth_error_mm": r["rms_depth_error_m"] * 1e3, "max_right_px": r["max_right_px"]}
        for r in pinhole_model_error(config)
    ]


def plot(tables: dict, path) -> None:
    """PNG of the largest 3-D error against depth, one line per case and centre model."""
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot()
    for name, rows in tables.items():
        ax.plot([r["z_mm"] for r in rows], [r["max_error_mm"] for r in rows], "o-" if "fit" in name else "s--", label=name)
    ax.set_xlabel("depth Z (mm)")
    ax.set_ylabel("largest 3-D error (mm)")
    ax.set_title("Pinhole model of the 3 mm BK7 splitter vs exact projection")
    ax.grid(True, alpha=0.3)
    ax.legend()
    atomic_write_figure(path, fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m psvs_sim.optics.model_error", description=__doc__.split("\n")[0])
    parser.add_argument("--plot", metavar="PNG", help="also write the error-vs-depth plot here")
    args = parser.parse_args(argv)
    out = {f"case{case}_{model}": _table_mm(PSVSConfig(case=case, centre_model=model)) for case in (1, 2) for model in ("fit", "eq11")}
    if args.plot:
        plot(out, args.plot)
    sys.stdout.write(to_json(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
