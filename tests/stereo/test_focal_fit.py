"""Seed 002's focal-length fit: exact on exact data, and on rendered disparities within 3x the
error measured (a biased baseline or disparity shows)."""

import numpy as np
import pytest

from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments.stereo.focal_fit import SEED002_LENSES_PX, fit_focal_px, plot_fig6_fig7, seed002_fits


def test_fit_is_exact_on_exact_pairs():
    Z = np.linspace(0.1, 2.0, 20)
    assert fit_focal_px(Z, 877.68 * 0.128 / Z, 0.128) == pytest.approx(877.68, rel=1e-12)
    with pytest.raises(InvalidInputError, match="disparity"):
        fit_focal_px([1.0, 2.0], [10.0, -1.0], 0.128)
    with pytest.raises(InvalidInputError, match="at least 2"):
        fit_focal_px([1.0], [10.0], 0.128)


#: Bounds on the fit's error (%): 3x the -0.0034 % / -0.0375 % that the rendered disparities give
#: (pixel quantisation of the centroids; fixed scene, no noise). A baseline or disparity off by
#: 0.4 % moves the fit by 0.4 %.
FOCAL_ERROR_PCT = {"6mm": 0.011, "2.5mm": 0.12}


def test_rendered_fit_recovers_both_lenses():
    fits = seed002_fits()
    for fit in fits:
        assert abs(fit.error_pct) < FOCAL_ERROR_PCT[fit.name], fit.name
        assert fit.focal_true_px == SEED002_LENSES_PX[fit.name]
    by = {f.name: f for f in fits}
    # The long lens cannot see a point 64 mm off its axis at 100 mm in a 640 px image.
    assert by["6mm"].skipped_m == [pytest.approx(0.1)] and by["2.5mm"].skipped_m == []
    fig6, fig7 = plot_fig6_fig7(fits)
    assert len(fig6.axes[0].lines) == 4 and len(fig7.axes[0].lines) == 2
