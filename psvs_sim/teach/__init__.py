"""Teaching by showing (paper Section VI-E, Fig. 17).

An operator drives the TOB, a pin under it, along an object's edges; the PSVS keeps the
moving TOB at the servo goal while its pose in the robot base frame is recorded every
70 ms; the arm then replays the recorded path in real time at the 28 ms cycle.

* :mod:`psvs_sim.teach.shapes` -- the trapezium piece and other paths (geometry, MJCF geom).
* :mod:`psvs_sim.teach.operator` -- the operator model: TOB pose as a function of time.
* :mod:`psvs_sim.teach.resample` -- 70 ms samples to the 28 ms replay cycle.
* :mod:`psvs_sim.teach.teach` -- the teach run (servo loop tracking the moving TOB).
* :mod:`psvs_sim.teach.replay_plan` -- planning a replay (tool, resampling, IK, reachability, limits).
* :mod:`psvs_sim.teach.streamer` -- Ruckig position streaming to the arm's actuators.
* :mod:`psvs_sim.teach.replay` -- the replay run and its accuracy.
* :mod:`psvs_sim.teach.replay_report` -- a path file's replay and its files (CSV, JSON, Fig. 17).
"""
