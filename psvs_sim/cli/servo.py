"""``psvs-sim servo``: the paper's paradigm 1, PBVS from the initial to the final state (Figs. 14-16)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from psvs_sim.control.pbvs import AdaptiveGain
from psvs_sim.errors import InvalidInputError
from psvs_sim.scenario import load_scenario
from psvs_sim.sim.report import write_outputs
from psvs_sim.sim.servo import DEFAULT_GAIN, run_servo, servo_setup
from psvs_sim.validation import positive


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="output directory (created if missing)")
    parser.add_argument("--scenario", default="paradigm1",
                        help="a bundled scenario (psvs-sim scenario list) or a scenario file (default paradigm1)")
    parser.add_argument("--mode", choices=("image", "fast"), default=None,
                        help="image: rendered complex images (full fidelity); fast: exact LED projection + centroid "
                             "noise (default: the scenario's)")
    parser.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                        help="default sensor noise (--no-noise: noise-free images / centroids; default: the scenario's)")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds at most (default 20: the noise-free rendered-image run needs about 16)")
    parser.add_argument("--gain", default=None,
                        help="PBVS gain: a number (constant) or l0,linf,slope0 (ViSP adaptive gain); default the paradigm's")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--tol-mm", type=float, default=None,
                        help="convergence tolerance in mm (default 0.5 with noise, 0.1 without)")
    parser.add_argument("--tol-deg", type=float, default=None,
                        help="convergence tolerance in deg (default 0.2 with noise, 0.05 without)")
    parser.add_argument("--latency", type=float, default=None, help="frame processing latency in ms (default 1/60 s)")


def parse_gain(text):
    """``"1.5"`` -> 1.5; ``"4,0.4,30"`` -> AdaptiveGain(4, 0.4, 30); None -> None."""
    if text is None:
        return None
    try:
        parts = [float(p) for p in str(text).split(",")]
    except ValueError:
        raise InvalidInputError(f"--gain must be a number or l0,linf,slope0, got {text!r}") from None
    if len(parts) == 1:
        return positive(parts[0], "--gain")
    if len(parts) == 3:
        return AdaptiveGain(*parts)
    raise InvalidInputError(f"--gain must be a number or l0,linf,slope0, got {text!r}")


def run_paradigm1(out, mode=None, noise=None, duration=20.0, gain=None, seed=0, latency_ms=None,
                  tol_mm=None, tol_deg=None, scenario="paradigm1") -> dict:
    """Run the PBVS servo of ``scenario`` (default paradigm 1) and write its files into ``out``,
    the scenario it ran among them (``scenario.json``: ``--scenario OUT/scenario.json`` repeats
    the run); ``mode``, ``noise`` and ``latency_ms`` override the scenario's. Returns the summary."""
    duration = positive(duration, "--duration")
    sensor = {k: v for k, v in (("mode", mode), ("noise", noise)) if v is not None}
    changes = {"sensor": sensor} if sensor else {}
    if latency_ms is not None:
        changes["timing"] = {"latency_s": positive(latency_ms, "--latency", strict=False) / 1e3}
    scn = load_scenario(scenario, **changes)
    noise = scn.sensor.noise
    tol_mm = (0.5 if noise else 0.1) if tol_mm is None else positive(tol_mm, "--tol-mm")
    tol_deg = (0.2 if noise else 0.05) if tol_deg is None else positive(tol_deg, "--tol-deg")
    setup = servo_setup(scn, gain=DEFAULT_GAIN if gain is None else gain)
    print(f"servo: scenario {scn.name}, mode {scn.sensor.mode}, noise {'on' if noise else 'off'}, up to {duration:g} s "
          "simulated", file=sys.stderr)
    run = run_servo(setup, duration_s=duration, seed=seed, tol_mm=tol_mm, tol_deg=tol_deg)
    setup.close()
    paths = write_outputs(run, Path(out))
    paths["scenario.json"] = scn.save(Path(out) / "scenario.json")
    s = run.summary
    print(f"servo: {'converged' if s['converged'] else 'NOT converged'} after {s['sim_time_s']:.2f} s "
          f"({s['cycles']} cycles); final error {s['final_position_error_mm']:.3f} mm, "
          f"{s['final_orientation_error_deg']:.3f} deg; {len(paths)} files written", file=sys.stderr)
    return s


def run(args) -> int:
    out = args.outputs.folder("--out", args.out)
    s = run_paradigm1(out, args.mode, args.noise, args.duration, parse_gain(args.gain), args.seed, args.latency,
                      args.tol_mm, args.tol_deg, args.scenario)
    return 0 if s["converged"] else 1
