"""The rendered prism sensor against the independent scalar ray trace: a point light lands
where the trace says, per band; white light smears vertical edges, narrow LED bands do not."""

import numpy as np
import pytest
from prism_scalar import image_angle

from psvs_sim.experiments.prism.edge_width import edge_width_px
from psvs_sim.experiments.prism.scenes import PrismScene
from psvs_sim.experiments.prism.spectra import CHANNEL, Illumination, channel_weights
from psvs_sim.experiments.prism.trace import LEFT, RIGHT
from psvs_sim.experiments.prism.views import PrismSensorConfig

CFG = PrismSensorConfig(320, 240)


@pytest.fixture(scope="module")
def scene():
    s = PrismScene(CFG, board=None, edge=True, point_radius_m=0.002)
    yield s
    s.close()


def blob_centroids(channel: np.ndarray, cx: float, thr: float = 20.0) -> dict[int, tuple[float, float]]:
    out = {}
    v, u = np.mgrid[0 : channel.shape[0], 0 : channel.shape[1]]
    for h, m in ((LEFT, u < cx), (RIGHT, u > cx)):
        w = np.where(m & (channel > thr), channel, 0.0)
        out[h] = (float((w * u).sum() / w.sum()), float((w * v).sum() / w.sum()))
    return out


@pytest.mark.parametrize("band", ["red", "green", "blue"])
def test_point_light_lands_where_the_scalar_trace_says(scene, band):
    x, z = 0.02, 0.8
    scene.place_at("edge", z_m=-10.0)
    scene.place_at("point", x_m=x, z_m=z)
    illum = Illumination.band(band)
    frame = scene.render(illum)
    got = blob_centroids(frame.irradiance[:, :, CHANNEL[band]], CFG.K[0, 2])
    lams, w = channel_weights(illum)
    w = w[CHANNEL[band]]
    p = CFG.prism
    K = CFG.K
    for h in (LEFT, RIGHT):
        us = [K[0, 2] + K[0, 0] * np.tan(image_angle(x, z, p.index(lam), p.alpha, p.base_distance_m, p.base_width_m, side=h))
              for lam in lams]
        u_true = float(np.sum(w * np.array(us)) / w.sum())
        print(f"point light {band} {'left' if h == LEFT else 'right'} half: rendered - traced = "
              f"{got[h][0] - u_true:+.3f} px (u), {got[h][1] - K[1, 2]:+.3f} px (v)")
        assert got[h][0] == pytest.approx(u_true, abs=0.5), (band, h)
        assert got[h][1] == pytest.approx(K[1, 2], abs=0.5)
    scene.place_at("point", z_m=-10.0)


def test_white_light_smears_vertical_edges_and_narrow_bands_do_not(scene):
    scene.place_at("point", z_m=-10.0)
    scene.place_at("edge", x_m=-0.3, z_m=0.8)  # seen by the right half, 20 degrees off the axis

    def widths(illum):
        img = scene.render(illum).irradiance
        row = img[100]
        out = []
        for c in range(3):
            k = int(np.argmax(np.abs(np.diff(row[190:, c])))) + 190
            out.append(edge_width_px(row[k - 15 : k + 16, c]))
        col = img[:, k + 15, 0]
        kv = int(np.argmax(np.abs(np.diff(col))))
        return out, edge_width_px(col[kv - 12 : kv + 13])

    white, white_h = widths(Illumination("white"))
    for band, c in CHANNEL.items():
        led, _ = widths(Illumination.band(band))
        assert led[c] < 1.5, band
        assert white[c] > led[c] + 0.5, band  # the band's own channel under white light is wider
    assert white_h < 1.0  # edges perpendicular to the apex stay sharp in white light
