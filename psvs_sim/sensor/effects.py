"""Sensor effects applied to a complex image before it is quantised to 8 bits.

The image model, in order (each step is physically earlier than the next):

1. ambient light: a uniform stray-light level added to the irradiance (``ambient_dn``);
2. defocus: a Gaussian point-spread function of ``blur_sigma_px`` pixels (the lens
   blurs the irradiance before the sensor samples it);
3. exposure and gain: the irradiance is scaled by ``gain`` (exposure time times
   amplifier gain, relative to the exposure at which the scene was lit);
4. shot noise: photon counting with ``electrons_per_dn`` electrons making one digital
   number (DN), variance ``signal / electrons_per_dn`` DN^2 (Gaussian approximation);
5. read noise: Gaussian, ``read_noise_dn`` DN standard deviation.

Then the sensor's quantiser rounds to the nearest DN and saturates at 0 and 255:
:meth:`SensorEffects.to_uint8` does all of it (``ComplexCamera`` uses it);
:meth:`SensorEffects.apply` stops before the quantiser.

Randomness: the Gaussian draws come from OpenCV's generator (``cv2.randn``, about 5x
faster than NumPy's for a full frame), seeded for every image with a number drawn from
the ``numpy.random.Generator`` the caller passes, so that generator stays the one source
of randomness: the same generator state gives the same image. (This reseeds the global
OpenCV generator of the thread that draws the field, ``cv2.setRNGSeed``; code that relies
on it, e.g. ``cv2.kmeans`` with random centres, sees a state set by the last image.
``ComplexCamera`` draws its fields on a thread of its own.) The seed has 31 bits: one of
2^31 noise fields per image.

"The default sensor noise" of psvs_sim is ``SensorEffects()``: a 1/2-inch CCD of the
paper's era (Pulnix TM series, 8 bits): read noise 1.0 DN, 40 electrons per DN (a full
well of about 10 000 electrons over 255 DN), unit gain, a slight defocus of 0.5 px
(sharp focus is never perfect over the 400-1300 mm working range) and an ambient
stray-light level of 2 DN. ``SensorEffects.noiseless()`` turns every effect off, and
``ComplexCamera`` then skips this module entirely (the exact, fast path).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property

import cv2
import numpy as np

from psvs_sim.errors import ConfigError, InvalidInputError


@dataclass(frozen=True)
class SensorEffects:
    """Seeded sensor effects (see the module docstring for the model and the defaults)."""

    read_noise_dn: float = 1.0
    electrons_per_dn: float | None = 40.0  # None: no shot noise
    gain: float = 1.0
    blur_sigma_px: float = 0.5
    ambient_dn: float = 2.0

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "electrons_per_dn" and v is None:
                continue
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
                raise ConfigError(f"SensorEffects.{f.name} must be a finite number, got {v!r}")
        if self.read_noise_dn < 0 or self.blur_sigma_px < 0 or self.ambient_dn < 0:
            raise ConfigError(
                "SensorEffects.read_noise_dn, blur_sigma_px and ambient_dn must be >= 0, got "
                f"{self.read_noise_dn}, {self.blur_sigma_px}, {self.ambient_dn}"
            )
        if self.gain <= 0:
            raise ConfigError(f"SensorEffects.gain must be > 0, got {self.gain}")
        if self.electrons_per_dn is not None and self.electrons_per_dn <= 0:
            raise ConfigError(f"SensorEffects.electrons_per_dn must be > 0 or None, got {self.electrons_per_dn}")

    @classmethod
    def noiseless(cls) -> "SensorEffects":
        """Every effect off: the complex image is eq. 1 of the rendered views, nothing else."""
        return cls(read_noise_dn=0.0, electrons_per_dn=None, gain=1.0, blur_sigma_px=0.0, ambient_dn=0.0)

    @cached_property
    def is_noiseless(self) -> bool:
        return self == SensorEffects.noiseless()

    def apply(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The effects on a float image in DN (H, W) or (H, W, C); returns a new float32 image.

        Values are not clipped: saturation is the quantiser's job (:meth:`to_uint8`).
        """
        out = np.array(image, dtype=np.float32)  # a copy: the caller's image is left alone
        noise = self._signal_and_noise(out, self._draw_field(rng, out))
        if noise is not None:
            flat = out.reshape(noise.shape)
            cv2.add(flat, noise, dst=flat)
        return out

    def to_uint8(self, image: np.ndarray, rng: np.random.Generator, overwrite: bool = False) -> np.ndarray:
        """The effects and the quantiser: a new uint8 image of ``image``'s shape.

        Rounds to the nearest DN (exact halves to even, as ``np.rint``) and saturates at
        0 and 255. ``overwrite``: ``image`` is a float32 scratch buffer the effects may
        overwrite (saves a copy); otherwise it is left alone.
        """
        out = self._scratch(image, overwrite)
        return self.quantise(out, self._draw_field(rng, out), overwrite=True)

    def quantise(self, image: np.ndarray, field: np.ndarray | None, overwrite: bool = False) -> np.ndarray:
        """:meth:`to_uint8` with the image's noise field drawn already (:meth:`noise_field`;
        None when :meth:`noise_seed` gave None), e.g. on another thread while the image was
        rendered; ``field`` is overwritten."""
        out = self._scratch(image, overwrite)
        rows = (out.shape[0], out.size // max(out.shape[0], 1))
        if self._noisy:
            bad = not (isinstance(field, np.ndarray) and field.dtype == np.float32 and field.shape == rows)
        else:
            bad = field is not None
        if bad:
            want = f"a float32 noise field of shape {rows}" if self._noisy else "no noise field (these effects have no noise)"
            got = "None" if field is None else f"{getattr(field, 'dtype', type(field).__name__)} {getattr(field, 'shape', '')}"
            raise InvalidInputError(f"SensorEffects.quantise needs {want} for a {out.shape} image, got {got}")
        noise = self._signal_and_noise(out, field)
        flat = out.reshape(out.shape[0], -1)
        # OpenCV adds in float32 and converts with saturate_cast: round half to even, clip 0..255.
        result = cv2.add(flat, 0.0 if noise is None else noise, dtype=cv2.CV_8U)
        return result.reshape(out.shape)

    @property
    def _noisy(self) -> bool:
        return self.read_noise_dn != 0 or self.electrons_per_dn is not None

    def noise_seed(self, rng: np.random.Generator) -> int | None:
        """The seed of one image's noise field, drawn from ``rng``; None without noise."""
        return int(rng.integers(1, 2**31)) if self._noisy else None

    def noise_field(self, seed: int, out: np.ndarray) -> np.ndarray:
        """The Gaussian draws of the image whose noise seed is ``seed``, into ``out`` (float32,
        one row per image row, a column per pixel and channel): unit-variance draws that the
        per-pixel sigma scales, or the read noise itself without shot noise. Seeds the calling
        thread's OpenCV generator."""
        cv2.setRNGSeed(seed)
        return cv2.randn(out, 0.0, 1.0 if self.electrons_per_dn is not None else float(self.read_noise_dn))

    @staticmethod
    def _scratch(image: np.ndarray, overwrite: bool) -> np.ndarray:
        if overwrite and image.dtype == np.float32 and image.flags.c_contiguous:
            return image
        return np.array(image, dtype=np.float32)

    def _draw_field(self, rng: np.random.Generator, out: np.ndarray) -> np.ndarray | None:
        seed = self.noise_seed(rng)
        return None if seed is None else self.noise_field(seed, np.empty((out.shape[0], out.size // out.shape[0]), np.float32))

    def _signal_and_noise(self, out: np.ndarray, field: np.ndarray | None) -> np.ndarray | None:
        """Steps 1-3 in place on the C-contiguous float32 ``out``; returns the noise of
        steps 4-5 (a 2-D float32 array over ``out``'s rows, to be added), made from the
        image's noise ``field`` in place, or None."""
        # Pointwise steps run on a one-channel view: OpenCV would apply a bare-float scalar
        # to the first channel of a multichannel array only.
        flat = out.reshape(out.shape[0], -1)
        if self.ambient_dn:
            cv2.add(flat, float(self.ambient_dn), dst=flat)
        if self.blur_sigma_px > 0:
            cv2.GaussianBlur(out, (0, 0), self.blur_sigma_px, dst=out, borderType=cv2.BORDER_REFLECT)
        if self.gain != 1.0:
            cv2.multiply(flat, float(self.gain), dst=flat)
        # Shot and read noise are independent and zero-mean: one Gaussian draw with the summed
        # variance. Poisson counts are Gaussian to within a few % above ~20 electrons (0.5 DN
        # at the default 40 e-/DN), and the ambient level keeps every pixel above that.
        if field is None or self.electrons_per_dn is None:
            return field
        read_var = float(self.read_noise_dn) ** 2
        sigma = cv2.addWeighted(flat, 1.0 / self.electrons_per_dn, flat, 0.0, read_var)  # read^2 + signal / e-
        cv2.max(sigma, read_var, dst=sigma)  # a negative signal has no shot noise
        cv2.sqrt(sigma, dst=sigma)
        return cv2.multiply(field, sigma, dst=field)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def apply_effects(image: np.ndarray, effects, rng: np.random.Generator) -> np.ndarray:
    """A rendered RGB view as the monochrome camera's 8-bit image with ``effects``
    (a :class:`SensorEffects`: ambient, blur, gain, shot and read noise),
    the same model the PSVS's complex image gets."""
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    if effects is None or effects.is_noiseless:
        return gray
    return np.clip(np.rint(effects.apply(gray.astype(np.float32), rng)), 0, 255).astype(np.uint8)
