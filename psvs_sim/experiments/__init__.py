"""The experiments that reproduce the seed papers, built on the core simulator (which never
imports them):

- :mod:`~psvs_sim.experiments.accuracy`: the PSVS's measurement accuracy (main paper,
  Section VI-D, Table I, Fig. 13);
- :mod:`~psvs_sim.experiments.edges`: the edge correspondence algorithm for general scenes
  (main paper, Section V, Figs. 8-10);
- :mod:`~psvs_sim.experiments.stereo`: the two-camera rig of seed 002 and the comparison of
  the main paper's Section VII (Fig. 18);
- :mod:`~psvs_sim.experiments.prism`: the prism single-camera stereo sensor of seed 001;
- :mod:`~psvs_sim.experiments.lut`: seed 001's model-free look-up-table calibration, of the
  prism sensor and of the PSVS.
"""
