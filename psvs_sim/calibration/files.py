"""The PSVS calibration file: the model perception should use plus how it was obtained.

``psvs_sim.psvs_calibration`` v2 (``psvs_sim.fileio``: atomic, schema name + version +
units, validated) -- ``model``: ``"paper"`` (the calibration says the PSVS is ideal:
perception uses the paper's equations with the calibrated ``PSVSConfig`` in ``config``, SI
units as in ``PSVSConfig.to_dict``) or ``"general"`` (``general``: the two-view model,
``CalibratedPSVS.to_dict``, with the paper's model of the same calibration in ``config``
for comparison), and the ``report``. A v1 file is ``"paper"``.

``report`` holds the number of views, reprojection RMS (px), the hand-eye method and its
board scatter (:func:`psvs_sim.calibration.bench.calibration_report`);
:func:`load_psvs_calibration` returns a model the reconstruction code uses exactly like the
true one; ``load_psvs_calibration(path, expect=config)`` refuses a calibration of another
PSVS (image size, baseline). The two-camera rig's file is
:mod:`psvs_sim.experiments.stereo.calibrate`'s.
"""

from __future__ import annotations

from psvs_sim.errors import FileFormatError, PsvsSimError
from psvs_sim.fileio import read_json_document, require, write_json_document
from psvs_sim.optics.config import PSVSConfig
from psvs_sim.perception.two_view import CalibratedPSVS

PSVS_SCHEMA = "psvs_sim.psvs_calibration"
VERSION = 1
PSVS_VERSION = 2
MODELS = ("paper", "general")
#: A calibration belongs to a PSVS whose drawn baseline is within this fraction of its own.
BASELINE_MATCH = 0.05

REPORT_UNITS = {"rms_*_px": "px", "board_scatter_mm": "mm", "board_scatter_deg": "deg", "relative_rotation_deg": "deg"}
PSVS_UNITS = {"config": "SI (m, rad, px for pixel quantities), as PSVSConfig.to_dict", **REPORT_UNITS}


def save_psvs_calibration(path, model, report: dict, paper=None):
    """Write the model perception should use: a ``PSVSConfig`` (the paper's equations) or a
    ``CalibratedPSVS`` (the general model; ``paper`` its paper's model, for comparison)."""
    if isinstance(model, CalibratedPSVS):
        payload = {"model": "general", "general": model.to_dict(), "config": None if paper is None else paper.to_dict()}
    else:
        payload = {"model": "paper", "config": model.to_dict()}
    return write_json_document(path, PSVS_SCHEMA, PSVS_VERSION, PSVS_UNITS, {**payload, "report": report})


def load_psvs_calibration(path, expect=None):
    """The model in a PSVS calibration file: a ``PSVSConfig`` or a ``CalibratedPSVS``.
    ``expect``: the PSVS (``PSVSConfig``) the calibration must belong to -- same image
    size, drawn baseline within ``BASELINE_MATCH`` -- else a FileFormatError naming the field."""
    doc = read_json_document(path, PSVS_SCHEMA, (VERSION, PSVS_VERSION))
    kind = doc.get("model", "paper") if doc["schema_version"] == PSVS_VERSION else "paper"
    if kind not in MODELS:
        raise FileFormatError(f"{path}: field 'model' is {kind!r}, must be one of {list(MODELS)}")
    try:
        if kind == "general":
            model = CalibratedPSVS.from_dict(require(doc, "general", str(path)), f"{path}: general")
        else:
            model = PSVSConfig.from_dict(require(doc, "config", str(path)))
    except FileFormatError:
        raise
    except (PsvsSimError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{path}: invalid calibrated PSVS configuration: {exc}") from None
    if expect is not None:
        _check_belongs(path, model.design if kind == "general" else model, expect)
    return model


def _check_belongs(path, design, expect) -> None:
    for name in ("width_px", "height_px"):
        if getattr(design, name) != getattr(expect, name):
            raise FileFormatError(f"{path}: a calibration of another PSVS: its {name} is {getattr(design, name)}, "
                                  f"this PSVS's is {getattr(expect, name)}")
    if abs(design.baseline_m - expect.baseline_m) > BASELINE_MATCH * expect.baseline_m:
        raise FileFormatError(f"{path}: a calibration of another PSVS: its baseline_m is {design.baseline_m:.4f} m, "
                              f"this PSVS's is {expect.baseline_m:.4f} m")
