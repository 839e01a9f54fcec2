"""The files of a servo run (:func:`psvs_sim.sim.report.write_outputs`) read back: the images
pixel for pixel, the CSV log and ``summary.json`` value for value, and the data of each plotted
line of Figs. 15-16 against the log's columns (the figures caught as they are written)."""

import csv

import cv2
import numpy as np
import pytest

from psvs_sim.fileio import read_json_document
from psvs_sim.sim import report
from psvs_sim.sim.servo import LOG_COLUMNS, ServoRun

N = 7


def _run(images=True):
    rng = np.random.default_rng(1)
    rows = []
    for k in range(N):
        row = [float(x) for x in rng.normal(0.0, 10.0, len(LOG_COLUMNS))]
        row[LOG_COLUMNS.index("cycle")] = k
        row[LOG_COLUMNS.index("status")] = "found" if k % 2 else "lost"
        rows.append(row)
    summary = {"converged": True, "convergence_time_s": 1.25, "final_state": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}
    img = rng.integers(0, 256, (12, 16), dtype=np.uint8)
    rgb = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    return ServoRun(rows, summary, img if images else None, rgb if images else None)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """One run's files (in a directory not yet there) and its figures, caught as they are written."""
    caught = {}
    write = report.atomic_write_figure

    def catch(path, fig):
        caught[path.name] = fig
        return write(path, fig)

    run, out = _run(), tmp_path_factory.mktemp("report") / "new" / "dir"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report, "atomic_write_figure", catch)
        paths = report.write_outputs(run, out)
    return run, out, paths, caught


def test_every_file_is_written_and_reads_back(written):
    run, out, paths, _ = written
    names = {"fig14_initial.png", "fig14_final.png", "fig15_translation.png", "fig16_velocity.png", "run.csv",
             "summary.json"}
    assert set(paths) == names and all(paths[n] == out / n and paths[n].is_file() for n in names)
    np.testing.assert_array_equal(cv2.imread(str(paths["fig14_initial.png"]), cv2.IMREAD_UNCHANGED), run.initial_image)
    rgb = cv2.cvtColor(cv2.imread(str(paths["fig14_final.png"]), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(rgb, run.final_image)
    with open(paths["run.csv"], newline="") as f:
        table = list(csv.reader(f))
    assert table[0] == list(LOG_COLUMNS) and len(table) == N + 1
    for row, back in zip(run.rows, table[1:]):
        for v, b in zip(row, back):
            assert (b == v) if isinstance(v, str) else float(b) == pytest.approx(v, rel=1e-8)  # 9 digits
    doc = read_json_document(paths["summary.json"], report.SUMMARY_SCHEMA, (1,))
    assert doc["schema_version"] == report.SUMMARY_VERSION == 1
    assert doc["units"] == report.SUMMARY_UNITS
    assert {k: doc[k] for k in run.summary} == run.summary
    for name in ("fig15_translation.png", "fig16_velocity.png"):
        png = cv2.imread(str(paths[name]))
        assert png is not None and png.shape[0] > 100 and png.shape[1] > 100


def test_a_run_without_images_writes_no_fig14(tmp_path):
    paths = report.write_outputs(_run(images=False), tmp_path)
    assert "fig14_initial.png" not in paths and "fig14_final.png" not in paths
    assert not (tmp_path / "fig14_initial.png").exists() and not (tmp_path / "fig14_final.png").exists()
    assert (tmp_path / "fig15_translation.png").is_file() and (tmp_path / "fig16_velocity.png").is_file()


def _lines(ax):
    return [(line.get_label(), line.get_xdata(), line.get_ydata()) for line in ax.get_lines()]


def test_fig15_plots_the_flange_translation_and_fig16_its_twist(written):
    run, _, _, figures = written
    n = np.arange(N)
    axes = figures["fig15_translation.png"].axes
    assert len(axes) == 3
    for ax, a in zip(axes, "xyz"):
        ((_, x, y),) = _lines(ax)
        np.testing.assert_array_equal(x, n)
        np.testing.assert_array_equal(y, run.column(f"{a}_mm"))
        assert ax.get_ylabel() == f"{a.upper()} (mm)"
    # stacked top to bottom, the title on the first, the sample axis on the last
    assert [ax.get_position().y0 for ax in axes] == sorted((ax.get_position().y0 for ax in axes), reverse=True)
    assert axes[0].get_title().startswith("Fig. 15") and axes[2].get_xlabel().startswith("sample")
    assert axes[1].get_title() == "" and axes[0].get_xlabel() == "" and axes[1].get_xlabel() == ""

    axes = figures["fig16_velocity.png"].axes
    assert len(axes) == 2 and axes[0].get_position().y0 > axes[1].get_position().y0
    for ax, kind in zip(axes, "vw"):
        lines = _lines(ax)
        assert [label for label, _, _ in lines] == [f"{kind}{a}" for a in "xyz"]
        unit = "mm_s" if kind == "v" else "deg_s"
        for (_, x, y), a in zip(lines, "xyz"):
            np.testing.assert_array_equal(x, n)
            np.testing.assert_array_equal(y, run.column(f"{kind}{a}_{unit}"))
        assert [t.get_text() for t in ax.get_legend().get_texts()] == [f"{kind}{a}" for a in "xyz"]
    assert axes[0].get_ylabel() == "translation (mm/s)" and axes[1].get_ylabel() == "rotation (deg/s)"
    assert axes[0].get_title().startswith("Fig. 16") and axes[1].get_title() == ""
    assert axes[1].get_xlabel().startswith("sample") and axes[0].get_xlabel() == ""


def test_figs_15_and_16_draw_their_panels_at_one_scale(written):
    """The two figures side by side in a report: the same width, and every panel (axes row) of
    the three-panel Fig. 15 as tall as those of the two-panel Fig. 16."""
    _, _, _, figures = written
    (w15, h15), (w16, h16) = (figures[n].get_size_inches() for n in ("fig15_translation.png", "fig16_velocity.png"))
    assert w15 == w16 and h15 / 3 == pytest.approx(h16 / 2, rel=1e-12)


def test_every_plotted_line_is_at_least_a_pixel_wide_in_the_png(written):
    """Legibility at the resolution the PNGs are written at (their stored dpi): a line thinner
    than one pixel (72 / dpi points) is drawn as a faint anti-aliased grey."""
    from PIL import Image

    _, _, paths, figures = written
    for name, fig in figures.items():
        dpi = Image.open(paths[name]).info["dpi"][0]
        widths = [line.get_linewidth() for ax in fig.axes for line in ax.get_lines()]
        assert len(widths) == {"fig15_translation.png": 3, "fig16_velocity.png": 6}[name]
        assert min(widths) * dpi / 72 >= 1.0, (name, dpi, widths)
