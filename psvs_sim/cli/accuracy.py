"""``psvs-sim accuracy --out DIR``: the measurement-accuracy experiment of Section VI-D
(:mod:`psvs_sim.experiments.accuracy`).

The Fig. 12 circle pattern (10 mm circles, 20 mm apart) lies still; the PSVS on the arm's
flange looks straight at it and the arm moves it away 50 mm at a time along the camera
Z axis: 16 positions, 505 to 1255 mm, as Table I. Each complex image gives the depth of
the pattern, a circle's diameter and the distance between the centres of the first and
last circles of the middle row (:mod:`psvs_sim.perception.pattern`), compared with the
ground truth of the simulated state (the camera pose from the arm's joints through the
hand-eye transform, the pattern pose from the scene). ``--rig bench`` uses the
robot-free bench scene's mocap rig instead of the arm.

Writes ``accuracy.csv`` and ``accuracy.json`` (one row per position) and
``accuracy.png`` (Fig. 13(a): depth error % against depth; Fig. 13(b): measured and
true centre distances against the calculated depth). With sensor noise (default)
each position is imaged ``--repeats`` times: the spread of the measured depth must
grow as Z^2 (seed 002: dZ = Z^2 dd / (f b)); the fit is in ``accuracy.json``.

``--psvs realistic`` images a built PSVS (``PSVSConfig.realistic()``, or the tolerances of
``--config`` or of the ``--scenario``'s PSVS record; a drawn record gets the preset's) and
measures every frame twice: with its nominal model (the drawing, the paper's equations)
and with the model its own calibration gives
(:func:`psvs_sim.calibration.built_psvs.calibrate_built_psvs`, rendered chessboard views,
written to ``calibration.json``); the rows carry a ``model`` column (nominal |
calibrated) and ``model_kind`` (the equations used).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from psvs_sim.calibration.built_psvs import BUILT_VIEWS
from psvs_sim.calibration.zhang import MIN_VIEWS
from psvs_sim.errors import InvalidInputError
from psvs_sim.experiments import accuracy
from psvs_sim.optics import PSVSConfig
from psvs_sim.optics.config import TOLERANCES
from psvs_sim.scenario import load_scenario
from psvs_sim.sensor.effects import SensorEffects


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (accuracy.csv, accuracy.json, accuracy.png)")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=True,
                   help="default sensor noise (SensorEffects()) or none (--no-noise); default: noise")
    p.add_argument("--rig", choices=["arm", "bench"], default="arm",
                   help="move the PSVS with the arm (default, as the paper) or with the bench scene's mocap rig")
    p.add_argument("--robot", default="puma761", help="robot model for --rig arm (default puma761)")
    p.add_argument("--config", metavar="FILE", help="PSVS configuration JSON (default: the paper's PSVS, case 2)")
    p.add_argument("--scenario", default=None,
                   help="take the robot and the PSVS from a scenario (a bundled name or a file) instead of "
                        "--robot and --config; it is written beside the results")
    p.add_argument("--repeats", type=int, default=None, help="frames per position (default 8 with noise, 1 without)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.add_argument("--psvs", choices=["drawing", "realistic"], default="drawing",
                   help="the PSVS as drawn (default) or as built (realistic tolerances: nominal vs calibrated model)")
    p.add_argument("--calibration-views", type=int, default=None,
                   help="with --psvs realistic: chessboard views planned for its calibration (default 150)")


def run(args) -> int:
    # Deferred: `psvs-sim --help` builds every command's parser, and these pull in MuJoCo,
    # OpenCV, Numba and Pinocchio.
    scenario = None
    if args.scenario is not None:
        if args.config:
            raise InvalidInputError("give --scenario or --config, not both: the scenario names the PSVS")
        scenario = load_scenario(args.scenario)
        args.robot = scenario.robot
    config = scenario.psvs if scenario is not None else PSVSConfig.load(args.config) if args.config else PSVSConfig()
    repeats = args.repeats if args.repeats is not None else (8 if args.noise else 1)
    if not 1 <= repeats <= 1000:
        raise InvalidInputError(f"--repeats must lie in [1, 1000], got {repeats}")
    n_cal = args.calibration_views if args.calibration_views is not None else BUILT_VIEWS
    if args.psvs == "realistic" and not MIN_VIEWS <= n_cal <= 10000:
        raise InvalidInputError(f"--calibration-views must lie in [{MIN_VIEWS}, 10000], got {n_cal}")
    source = "scenario.psvs" if scenario is not None else args.config
    if args.psvs == "drawing" and not config.is_ideal:
        raise InvalidInputError(f"{source} describes a built PSVS (non-zero tolerances): use --psvs realistic")
    out = args.outputs.folder("--out", args.out)
    effects = SensorEffects() if args.noise else SensorEffects.noiseless()
    models = {"nominal": config}
    if args.psvs == "realistic":
        if config.is_ideal:
            config = PSVSConfig.realistic(**{k: v for k, v in config.to_dict().items() if k not in TOLERANCES})
            if scenario is not None:  # the scenario written beside the results names the PSVS imaged
                scenario = scenario.replace(psvs=config.to_dict())
        models = accuracy.calibrated_models(config, n_cal, args.seed, effects, out)
    accuracy.run(out, config, models, args.rig, args.robot, effects, args.noise, repeats, args.seed, args.psvs)
    if scenario is not None:
        scenario.save(out / "scenario.json")
    final = Path(args.out)
    also = f", {final / 'scenario.json'}" if scenario is not None else ""
    print(f"accuracy: wrote {final / 'accuracy.csv'}, {final / 'accuracy.json'}, {final / 'accuracy.png'}{also}",
          file=sys.stderr)
    return 0
