"""Illumination spectra and camera channel responses (thesis Secs. 2.26.2, 3.8, 3.10.3).

The thesis lit its target with red, green and blue LED strips in turn; LEDs are narrow
sources (20-50 nm bandwidth, Sec. 5.1), modelled as Gaussians of ``fwhm_nm``. White light
is flat over 400-700 nm. The Sony IMX219's colour filters (Fig. 3.9) are modelled as
Gaussian responses; only their overlap matters here (which wavelengths a channel mixes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psvs_sim.errors import ConfigError

#: Default LED peak wavelengths (nm) of the bands.
BAND_NM = {"red": 630.0, "green": 530.0, "blue": 465.0}
CHANNEL = {"red": 0, "green": 1, "blue": 2}
#: Channel responses (peak nm, sigma nm) of an IMX219-like sensor.
RESPONSE = ((605.0, 40.0), (535.0, 42.0), (460.0, 40.0))


@dataclass(frozen=True)
class Illumination:
    """``kind`` 'led' (peak ``peak_nm``, ``fwhm_nm``) or 'white'."""

    kind: str = "led"
    peak_nm: float = 630.0
    fwhm_nm: float = 20.0

    def __post_init__(self):
        if self.kind not in ("led", "white"):
            raise ConfigError(f"Illumination.kind must be 'led' or 'white', got {self.kind!r}")
        if self.kind == "led" and not (400.0 <= self.peak_nm <= 700.0 and 1.0 <= self.fwhm_nm <= 100.0):
            raise ConfigError(f"LED peak_nm must be in [400, 700] and fwhm_nm in [1, 100], got {self.peak_nm}, {self.fwhm_nm}")

    @classmethod
    def band(cls, name: str, peak_nm: float | None = None, fwhm_nm: float = 20.0) -> "Illumination":
        if name not in BAND_NM:
            raise ConfigError(f"band must be one of {list(BAND_NM)}, got {name!r}")
        return cls("led", BAND_NM[name] if peak_nm is None else float(peak_nm), fwhm_nm)

    def samples_nm(self) -> np.ndarray:
        """Wavelengths at which the image is formed: 5 across an LED's line (+-2 sigma),
        a 10 nm grid over the visible for white light."""
        if self.kind == "white":
            return np.arange(400.0, 701.0, 10.0)
        s = self.fwhm_nm / (2.0 * np.sqrt(2.0 * np.log(2.0)))
        return self.peak_nm + s * np.array([-2.0, -1.0, 0.0, 1.0, 2.0])

    def spectrum(self, nm: np.ndarray) -> np.ndarray:
        if self.kind == "white":
            return np.ones_like(nm)
        s = self.fwhm_nm / (2.0 * np.sqrt(2.0 * np.log(2.0)))
        return np.exp(-0.5 * ((nm - self.peak_nm) / s) ** 2)


def channel_weights(illum: Illumination, rel_cut: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Wavelengths (m) and weights (3, K) of each colour channel: spectrum x response, the
    whole image normalised so that the brightest channel of a white board is 1. Wavelengths
    contributing less than ``rel_cut`` of the peak weight are dropped (cost, not accuracy)."""
    nm = illum.samples_nm()
    resp = np.array([np.exp(-0.5 * ((nm - c) / s) ** 2) for c, s in RESPONSE])
    w = resp * illum.spectrum(nm)[None, :]
    keep = w.max(axis=0) >= rel_cut * w.max()
    w = w[:, keep]
    w = w / w.sum(axis=1).max()
    return nm[keep] * 1e-9, w
