"""The paper's edge correspondence algorithm for general scenes (Section V).

From one complex image to corresponding edges, pairs of points, disparities and 3-D points:

- :mod:`~psvs_sim.experiments.edges.preprocess`: filter, threshold (histogram/Otsu or given), Roberts
  cross, thinning, 4-connected binary edges; the paper's two recipes (``RECIPES``);
- :mod:`~psvs_sim.experiments.edges.segments`: optional cuts at crossings and corners (segments of
  overlapping views);
- :mod:`~psvs_sim.experiments.edges.labels`: edges as labelled 8-connected components, their row
  limits and pixel counts, and a walk along each;
- :mod:`~psvs_sim.experiments.edges.stage1`: the corresponding edge (criteria 1-3, seeds, propagation)
  with a status for every initial edge;
- :mod:`~psvs_sim.experiments.edges.stage2`: equally spaced corresponding pairs and their disparities;
- :mod:`~psvs_sim.experiments.edges.matching`: automatic and semi-automatic selection of left-view edges;
- :mod:`~psvs_sim.experiments.edges.pipeline`: all of it plus the 3-D points (``run_edges``);
- :mod:`~psvs_sim.experiments.edges.accuracy`, :mod:`~psvs_sim.experiments.edges.figures`,
  :mod:`~psvs_sim.experiments.edges.report`: error against a ground truth and the quantisation bound,
  the images, the files;
- :mod:`~psvs_sim.experiments.edges.scenes`: the rendered test scenes (the only module here that
  imports MuJoCo; the rest is perception and runs on real complex images).
"""
