"""Learning controllers with Stable-Baselines3 and RLlib, and what a trained policy needs to
act again: its observation scaling, its residual over PBVS and its record (``policy.json``).

* :mod:`.observation`: fixed, documented scaling of every observation entry to about
  [-1, 1] (no running statistics: the scaling is a function of the env alone, so a saved
  policy acts the same in any process);
* :mod:`.residual`: the learner's action added to PBVS's (``--residual``);
* :mod:`.record`: ``policy.json`` (schema ``psvs_sim.trained_policy``), and the trained
  policy as a controller of ``psvs-sim evaluate`` (``sb3:DIR/model.zip``);
* :mod:`.sb3`: ``psvs-sim train`` (PPO, SAC), checkpoints, the learning curve, resume;
* :mod:`.rllib`: an env creator for Ray RLlib's workers.

Stable-Baselines3 (and torch) and Ray are optional extras (``[rl]``, ``[scale]``): they are
imported where a function needs them, and their absence is an error naming the install.
"""
