"""The two-camera stereo rig of seed 002 and the comparison of the main paper's Section VII (Fig. 18)."""
