"""Benchmarks of ``psvs-sim bench``. Each area is a module here with
``run(quick: bool) -> dict`` returning flat JSON figures; ratios are taken within one
run so that a noisy shared machine affects both sides alike."""

#: area name -> module in this package
AREAS = {
    "edges": "edges",
    "optics": "optics",
    "perception": "perception",
    "sensor": "sensor",
    "servo": "servo",
    "teach": "teach",
    "lut": "lut",
    "evaluate": "evaluate",
    "remote": "remote",
    "vector": "vector",
}
