"""Atomic writes and validated reads of the files users keep.

Every kept file is an open format (JSON, CSV, NPZ without pickles, PNG), written to a
temporary file in the same folder and moved into place with ``os.replace`` so that a
crash never leaves a half-written file. JSON documents carry ``schema`` (what the file
is), ``schema_version`` and ``units``; :func:`read_json_document` checks all three.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable

import cv2
import numpy as np

from psvs_sim.errors import FileFormatError


def default_mode(mode: int = 0o666) -> int:
    """``mode`` less the process's umask: what ``open`` or ``mkdir`` would give a new file or folder."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename), with the mode
    a plain ``open`` would give (``mkstemp`` alone makes every file 0600)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fchmod(fh.fileno(), default_mode())
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def to_json(obj: Any) -> str:
    """JSON text with NumPy values converted; NaN and inf are refused (not valid JSON)."""
    return json.dumps(obj, indent=2, default=_json_default, allow_nan=False) + "\n"


def atomic_write_json(path, obj: Any) -> Path:
    return atomic_write_text(path, to_json(obj))


def write_json_document(path, schema: str, version: int, units: dict, payload: dict) -> Path:
    """Write a kept JSON document with its schema name, version and units."""
    doc = {"schema": schema, "schema_version": version, "units": units, **payload}
    return atomic_write_json(path, doc)


def read_json_document(path, schema: str, versions: Iterable[int]) -> dict:
    """Read a kept JSON document, checking that it is the expected schema and a known version."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise FileFormatError(f"{path}: top level must be a JSON object")
    if doc.get("schema") != schema:
        raise FileFormatError(f"{path}: field 'schema' must be {schema!r}, got {doc.get('schema')!r}")
    versions = tuple(versions)
    if doc.get("schema_version") not in versions:
        raise FileFormatError(
            f"{path}: field 'schema_version' is {doc.get('schema_version')!r}; this version of psvs_sim reads {list(versions)}"
        )
    if not isinstance(doc.get("units"), dict):
        raise FileFormatError(f"{path}: field 'units' is missing or not an object")
    return doc


def require(doc: dict, key: str, where: str = "") -> Any:
    """``doc[key]``, or a FileFormatError naming the missing field and where it was expected."""
    if not isinstance(doc, dict) or key not in doc:
        raise FileFormatError(f"missing field {key!r}" + (f" in {where}" if where else ""))
    return doc[key]


def atomic_write_npz(path, schema: str, version: int, units: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write arrays as an uncompressed-safe NPZ (no object arrays, so it loads without pickles)."""
    meta = {"schema": schema, "schema_version": version, "units": units}
    out = {"__meta__": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
    for name, arr in arrays.items():
        arr = np.asarray(arr)
        if arr.dtype == object:
            raise TypeError(f"array {name!r} has dtype object; NPZ files here never hold pickles")
        out[name] = arr
    buf = io.BytesIO()
    np.savez_compressed(buf, **out)
    return atomic_write_bytes(path, buf.getvalue())


def read_npz(path, schema: str, versions: Iterable[int]) -> tuple[dict, dict[str, np.ndarray]]:
    """Read an NPZ written by :func:`atomic_write_npz`: returns (meta, arrays), pickles refused."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # zipfile, pickle-refusal and header errors all mean "corrupt"
        raise FileFormatError(f"{path}: not a readable NPZ file ({type(exc).__name__}: {exc})") from None
    if "__meta__" not in arrays:
        raise FileFormatError(f"{path}: missing '__meta__' record (schema, version, units)")
    try:
        meta = json.loads(arrays.pop("__meta__").tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise FileFormatError(f"{path}: '__meta__' record is corrupt") from None
    if meta.get("schema") != schema:
        raise FileFormatError(f"{path}: schema must be {schema!r}, got {meta.get('schema')!r}")
    versions = tuple(versions)
    if meta.get("schema_version") not in versions:
        raise FileFormatError(f"{path}: schema_version {meta.get('schema_version')!r}; this version reads {list(versions)}")
    return meta, arrays


def atomic_write_png(path, image: np.ndarray) -> Path:
    """Write a uint8 grayscale (H, W) or RGB (H, W, 3) image as PNG, atomically."""
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise TypeError(f"PNG images must be uint8 (H, W) or (H, W, 3), got {image.dtype} {image.shape}")
    bgr = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", bgr)
    if not ok:
        raise OSError(f"could not encode {path} as PNG")
    return atomic_write_bytes(path, buf.tobytes())


def atomic_write_figure(path, fig) -> Path:
    """Save a Matplotlib figure (made with ``matplotlib.figure.Figure``, no GUI) as PNG atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())


def atomic_write_csv(path, header: list[str], rows: Iterable[Iterable[Any]]) -> Path:
    """Write a CSV whose header names carry their units, e.g. ``x_mm``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([f"{v:.9g}" if isinstance(v, (float, np.floating)) else v for v in row])
    return atomic_write_text(path, buf.getvalue())
