"""Seed 001's model-free look-up-table calibration (thesis Sec. 3.11-3.12, Ch. 4).

:mod:`.table` (the sparse tables Cp(u, v, d), Cz(z) and their interpolation, the NPZ file),
:mod:`.circle_grid` (circle-grid detection and indexing, Algorithm 2), :mod:`.prism` (the
thesis' experiment on the simulated prism sensor, Fig. 4.1) and :mod:`.psvs` (the same
calibration applied to the PSVS).
"""
