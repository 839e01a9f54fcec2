"""Model-free look-up-table calibration of a two-view sensor (thesis Sec. 3.11-3.12, Ch. 4).

Calibration gives, per colour band, the sparse point table Cp(u, v, d) -- for every target
circle (grid index (i, j)) at every calibration depth k: its left-view position
(u_L, v_L) and its disparity d = u_R - u_L (right minus left: positive for the prism
sensor, where the right half of the sensor is the right viewpoint) -- and the distance
table Cz(z_k). A new match (u_L, v_L, d) is looked up through its EIGHT neighbours: the four
table circles around (u_L, v_L) on plane k and the four on plane k + 1, where plane k's
interpolated disparity d_k(u_L, v_L) (bilinear in the cell) and d_{k+1} bracket d; z follows
by linear interpolation between z_k and z_{k+1}, the thesis' "same offsets in the Cz table"
(``depth_interpolation="inverse"`` interpolates 1/z instead; ``interpolation="quadratic"``
replaces the bilinear cell by a quadratic fit over the 4 x 4 circles around it -- both
options measured against the thesis' scheme in ``lut.json``).

Lookups are O(1): each plane keeps a raster (image-sized) of the cell under every pixel, so
finding the four neighbours is one array read, and the number of planes is fixed (7 for
600-1200 mm). A match outside the calibrated region or whose disparity is outside the
bracketed range gets NaN and a status flag -- never an extrapolated number.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from psvs_sim.errors import FileFormatError, InvalidInputError
from psvs_sim.fileio import atomic_write_npz, read_npz

SCHEMA = "psvs_sim.lut_tables"
VERSION = 1
#: lookup status codes
OK, OUTSIDE_REGION, DEPTH_OUT_OF_RANGE = 0, 1, 2
#: rounding allowance (px) at the ends of the calibrated range: a match on the first or last
#: plane is in range, not an extrapolation
_EDGE_TOL_PX = 1e-6
STATUS_NAMES = {OK: "ok", OUTSIDE_REGION: "outside_calibrated_region", DEPTH_OUT_OF_RANGE: "depth_out_of_range"}


@dataclass
class BandTable:
    """Cp and Cz of one band: ``z_m`` (K,) increasing; ``ij`` (M, 2) grid indices; ``uL, vL, uR, vR``
    (K, M) px, NaN where circle m was not matched at depth k; ``image_size`` (W, H)."""

    band: str
    z_m: np.ndarray
    ij: np.ndarray
    uL: np.ndarray
    vL: np.ndarray
    uR: np.ndarray
    vR: np.ndarray
    image_size: tuple[int, int]
    interpolation: str = "bilinear"
    depth_interpolation: str = "linear"
    _cells: np.ndarray = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self.z_m = np.asarray(self.z_m, dtype=float)
        K, M = len(self.z_m), len(self.ij)
        if K < 2 or np.any(np.diff(self.z_m) <= 0) or not np.all(np.isfinite(self.z_m)):
            raise InvalidInputError(f"band {self.band!r}: calibration depths must be >= 2, finite and increasing, got {self.z_m}")
        for name in ("uL", "vL", "uR", "vR"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (K, M):
                raise InvalidInputError(f"band {self.band!r}: {name} must have shape {(K, M)}, got {a.shape}")
            setattr(self, name, a)
        self.ij = np.asarray(self.ij, dtype=int).reshape(M, 2)
        if self.interpolation not in ("bilinear", "quadratic"):
            raise InvalidInputError(f"interpolation must be 'bilinear' or 'quadratic', got {self.interpolation!r}")
        if self.depth_interpolation not in ("linear", "inverse"):
            raise InvalidInputError(f"depth_interpolation must be 'linear' or 'inverse', got {self.depth_interpolation!r}")
        self._ij_min = self.ij.min(axis=0)
        self._grid = np.full(tuple(self.ij.max(axis=0) - self._ij_min + 1), -1, dtype=int)
        self._grid[self.ij[:, 0] - self._ij_min[0], self.ij[:, 1] - self._ij_min[1]] = np.arange(M)
        self._build_cells()

    @property
    def d(self) -> np.ndarray:
        return self.uR - self.uL

    def _build_cells(self) -> None:
        """Cells (four present corners) per plane and the raster of cell ids under each pixel."""
        W, H = self.image_size
        pos = {tuple(ij): m for m, ij in enumerate(self.ij)}
        quads = []
        for (i, j), m00 in pos.items():
            c = [m00, pos.get((i + 1, j)), pos.get((i + 1, j + 1)), pos.get((i, j + 1))]
            if None not in c:
                quads.append(c)
        self.quads = np.asarray(quads, dtype=int).reshape(-1, 4)
        self._d = self.uR - self.uL
        self._cells = np.full((len(self.z_m), H, W), -1.0, dtype=np.float32)
        for k in range(len(self.z_m)):
            raster = self._cells[k]
            for q, corners in enumerate(self.quads):
                if np.all(np.isfinite(self.uL[k, corners])):
                    poly = np.column_stack([self.uL[k, corners], self.vL[k, corners]])
                    cv2.fillConvexPoly(raster, np.round(poly * 16).astype(np.int32), float(q), lineType=cv2.LINE_8, shift=4)

    def _quadratic(self, k: int, q: np.ndarray, uv: np.ndarray) -> np.ndarray:
        """d_k at ``uv`` from a least-squares quadratic in (u, v) over the 4 x 4 table circles
        around each cell ``q`` (needs >= 8 of them; else NaN)."""
        ij0 = self.ij[self.quads[q, 0]]
        off = np.array([(a, b) for b in range(-1, 3) for a in range(-1, 3)])
        gi = ij0[:, None, :] + off[None] - self._ij_min
        inb = np.all((gi >= 0) & (gi < np.array(self._grid.shape)), axis=2)
        m = np.where(inb, self._grid[np.clip(gi[..., 0], 0, self._grid.shape[0] - 1), np.clip(gi[..., 1], 0, self._grid.shape[1] - 1)], -1)
        w = (m >= 0) & np.isfinite(self.uL[k][np.maximum(m, 0)])
        du = np.where(w, self.uL[k][np.maximum(m, 0)] - uv[:, None, 0], 0.0) / 10.0
        dv = np.where(w, self.vL[k][np.maximum(m, 0)] - uv[:, None, 1], 0.0) / 10.0
        A = np.stack([np.ones_like(du), du, dv, du * du, du * dv, dv * dv], axis=2) * w[..., None]
        y = np.where(w, self._d[k][np.maximum(m, 0)], 0.0)
        AtA = np.einsum("npi,npj->nij", A, A) + 1e-9 * np.eye(6)
        coef = np.linalg.solve(AtA, np.einsum("npi,np->ni", A, y)[..., None])[..., 0]
        return np.where(w.sum(axis=1) >= 8, coef[:, 0], np.nan)  # the fit's value at the query point

    def plane_disparities(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(K, N) d_k(u, v) of every plane k in the table cell under (u, v); NaN outside the table.
        ``self.interpolation`` 'bilinear' (the thesis' four neighbours per plane) or 'quadratic'."""
        W, H = self.image_size
        ui = np.clip(np.rint(u).astype(int), 0, W - 1)
        vi = np.clip(np.rint(v).astype(int), 0, H - 1)
        q = self._cells[:, vi, ui].astype(int)  # one raster read per plane: O(1) in the table size
        inside = (q >= 0) & ((u >= 0) & (v >= 0) & (u <= W - 1) & (v <= H - 1))[None, :]
        out = np.full(q.shape, np.nan)
        kk, nn = np.nonzero(inside)
        if not kk.size:
            return out
        if self.interpolation == "quadratic":
            for k in np.unique(kk):
                m = kk == k
                out[k, nn[m]] = self._quadratic(k, q[k, nn[m]], np.column_stack([u[nn[m]], v[nn[m]]]))
            return out
        c = self.quads[q[kk, nn]]
        P = np.stack([self.uL[kk[:, None], c], self.vL[kk[:, None], c]], axis=2)
        s, t = inverse_bilinear(P, np.column_stack([u[nn], v[nn]]))
        dq = self._d[kk[:, None], c]
        out[kk, nn] = (1 - s) * (1 - t) * dq[:, 0] + s * (1 - t) * dq[:, 1] + s * t * dq[:, 2] + (1 - s) * t * dq[:, 3]
        return out

    def plane_disparity(self, k: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """d_k(u, v) of plane k alone (see :meth:`plane_disparities`)."""
        return self.plane_disparities(np.asarray(u, dtype=float), np.asarray(v, dtype=float))[k]

    def lookup(self, u, v, d) -> "Lookup":
        """Depths of matches (u_L, v_L, d) by eight-neighbour interpolation (module docstring)."""
        u, v, d = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (u, v, d))
        if not (u.shape == v.shape == d.shape) or u.ndim != 1:
            raise InvalidInputError(f"u, v, d must be equal-length 1-D arrays, got shapes {u.shape}, {v.shape}, {d.shape}")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v)) and np.all(np.isfinite(d))):
            raise InvalidInputError("u, v, d must be finite")
        dk = self.plane_disparities(u, v)  # (K, N)
        z = np.full(len(u), np.nan)
        status = np.full(len(u), OUTSIDE_REGION, dtype=np.int8)
        has = np.isfinite(dk)
        for k in range(len(self.z_m) - 1):
            a, b = dk[k], dk[k + 1]
            both = has[k] & has[k + 1]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            hit = both & (d >= lo - _EDGE_TOL_PX) & (d <= hi + _EDGE_TOL_PX) & (status != OK)
            with np.errstate(invalid="ignore", divide="ignore"):
                f = np.clip(np.where(b != a, (d - a) / (b - a), 0.0), 0.0, 1.0)
            if self.depth_interpolation == "linear":
                z[hit] = self.z_m[k] + f[hit] * (self.z_m[k + 1] - self.z_m[k])
            else:  # linear in 1/z: exact where disparity is affine in inverse depth (any triangulation)
                z[hit] = 1.0 / (1.0 / self.z_m[k] + f[hit] * (1.0 / self.z_m[k + 1] - 1.0 / self.z_m[k]))
            status[hit] = OK
        near = (status != OK) & (has.sum(axis=0) >= 2)
        status[near] = DEPTH_OUT_OF_RANGE
        return Lookup(z, status)


@dataclass
class Lookup:
    z_m: np.ndarray  # NaN where status != OK
    status: np.ndarray

    def require_ok(self) -> np.ndarray:
        """``z_m``, or InvalidInputError naming how many matches failed and why."""
        bad = self.status != OK
        if np.any(bad):
            reasons = {STATUS_NAMES[s]: int(np.sum(self.status == s)) for s in np.unique(self.status[bad])}
            raise InvalidInputError(f"{int(bad.sum())} of {len(self.status)} matches have no calibrated depth: {reasons}")
        return self.z_m


def inverse_bilinear(P: np.ndarray, q: np.ndarray, iterations: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """(s, t) in [0, 1]^2 with bilinear(P, s, t) = q; ``P`` (N, 4, 2) corners 00, 10, 11, 01. Newton."""
    s = np.full(len(q), 0.5)
    t = np.full(len(q), 0.5)
    p00, p10, p11, p01 = P[:, 0], P[:, 1], P[:, 2], P[:, 3]
    for _ in range(iterations):
        f = ((1 - s) * (1 - t))[:, None] * p00 + (s * (1 - t))[:, None] * p10 + (s * t)[:, None] * p11 + ((1 - s) * t)[:, None] * p01 - q
        ds = (1 - t)[:, None] * (p10 - p00) + t[:, None] * (p11 - p01)
        dt = (1 - s)[:, None] * (p01 - p00) + s[:, None] * (p11 - p10)
        det = ds[:, 0] * dt[:, 1] - ds[:, 1] * dt[:, 0]
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        s = s - (f[:, 0] * dt[:, 1] - f[:, 1] * dt[:, 0]) / det
        t = t - (ds[:, 0] * f[:, 1] - ds[:, 1] * f[:, 0]) / det
    return np.clip(s, 0.0, 1.0), np.clip(t, 0.0, 1.0)


def build_table(band: str, z_m, grids_per_depth: list, image_size: tuple[int, int], min_planes: int = 2) -> BandTable:
    """Cp/Cz of ``band`` from the indexed half grids (``circle_grid.HalfGrids``) at each depth: the
    circles matched (same index in both halves) at >= ``min_planes`` depths."""
    if len(grids_per_depth) != len(z_m):
        raise InvalidInputError(f"{len(grids_per_depth)} grids for {len(z_m)} depths")
    common = [set(g.left) & set(g.right) for g in grids_per_depth]
    for z, c in zip(z_m, common):
        if not c:
            raise InvalidInputError(f"band {band!r} at z = {1e3 * z:.0f} mm: no circle found in both halves")
    counts = {}
    for c in common:
        for ij in c:
            counts[ij] = counts.get(ij, 0) + 1
    ij = sorted(k for k, n in counts.items() if n >= min_planes)
    K, M = len(z_m), len(ij)
    arr = {n: np.full((K, M), np.nan) for n in ("uL", "vL", "uR", "vR")}
    for k, g in enumerate(grids_per_depth):
        for m, key in enumerate(ij):
            if key in g.left and key in g.right:
                arr["uL"][k, m], arr["vL"][k, m] = g.left[key]
                arr["uR"][k, m], arr["vR"][k, m] = g.right[key]
    return BandTable(band, np.asarray(z_m, dtype=float), np.asarray(ij).reshape(M, 2), image_size=tuple(image_size), **arr)


def depth_errors(z_est: np.ndarray, z_true: np.ndarray) -> dict:
    """Error figures (mm, % of depth) of the finite estimates ``z_est`` against ``z_true`` (m)."""
    ok = np.isfinite(z_est)
    e = 1e3 * (z_est[ok] - z_true[ok])
    if not e.size:
        return {"n": 0}
    rel = 100.0 * e / (1e3 * z_true[ok])
    return {"n": int(ok.sum()), "rms_mm": float(np.sqrt(np.mean(e**2))), "mean_mm": float(e.mean()),
            "median_abs_mm": float(np.median(np.abs(e))), "max_abs_mm": float(np.abs(e).max()),
            "rms_pct": float(np.sqrt(np.mean(rel**2)))}


def average_bands(lookups: list[Lookup]) -> Lookup:
    """Section 5.1: the mean of the bands' depths where every band has one (else NaN, flagged)."""
    z = np.stack([lk.z_m for lk in lookups])
    st = np.max(np.stack([lk.status for lk in lookups]), axis=0)
    return Lookup(np.where(st == OK, z.mean(axis=0), np.nan), st)


def save_tables(path, tables: dict[str, BandTable], sensor: str) -> None:
    """NPZ (no pickles): per band ``{band}_z_mm``, ``{band}_ij``, ``{band}_uL_px`` ...; ``bands``; ``image_size_px``."""
    if not tables:
        raise InvalidInputError("no tables to save")
    arrays = {"bands": np.array(sorted(tables), dtype="U8"), "sensor": np.array(sensor, dtype="U16")}
    size = {t.image_size for t in tables.values()}
    if len(size) != 1:
        raise InvalidInputError(f"tables of different image sizes: {size}")
    arrays["image_size_px"] = np.array(size.pop(), dtype=np.int64)
    for b, t in tables.items():
        arrays[f"{b}_z_mm"] = 1e3 * t.z_m
        arrays[f"{b}_ij"] = t.ij
        for n in ("uL", "vL", "uR", "vR"):
            arrays[f"{b}_{n}_px"] = getattr(t, n)
    atomic_write_npz(path, SCHEMA, VERSION, {"z": "mm", "u, v": "px", "ij": "grid index"}, arrays)


def load_tables(path) -> tuple[dict[str, BandTable], str]:
    """Read :func:`save_tables`' file; FileFormatError naming what is wrong in a corrupt one."""
    _, a = read_npz(path, SCHEMA, (VERSION,))
    try:
        bands = [str(b) for b in a["bands"]]
        size = tuple(int(x) for x in a["image_size_px"])
        sensor = str(a["sensor"])
        tables = {}
        for b in bands:
            tables[b] = BandTable(b, a[f"{b}_z_mm"] / 1e3, a[f"{b}_ij"], image_size=size,
                                  **{n: a[f"{b}_{n}_px"] for n in ("uL", "vL", "uR", "vR")})
    except KeyError as exc:
        raise FileFormatError(f"{path}: missing array {exc}") from None
    except (InvalidInputError, ValueError, TypeError) as exc:
        raise FileFormatError(f"{path}: invalid table ({exc})") from None
    return tables, sensor
