"""``psvs-sim tune``: a controller's parameters searched over an evaluation suite with Optuna
(in this process, or as Ray Tune trials), the study in a storage that several processes
share; see :mod:`.study`."""
