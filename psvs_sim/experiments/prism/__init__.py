"""The prism single-camera stereo sensor of seed 001.

Pure optics (NumPy only): :mod:`.glass` (Sellmeier N-BK7), :mod:`.trace` (the prism's
geometry, Snell's law in vector form at both faces, per wavelength), :mod:`.geometry`
(critical angle, total-internal-reflection band, binocular region, thesis Sec. 3.7,
Fig. 3.6), :mod:`.spectra` (LED / white illumination, camera channel responses).
The MuJoCo sensor is :mod:`.sensor`; the circle-grid calibration board is :mod:`.board`;
the scenes (calibration board, edge target, point light) are :mod:`.scenes`; the thesis'
calibration runs in :mod:`psvs_sim.experiments.lut.prism`.
"""
