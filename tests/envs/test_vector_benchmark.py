"""The vector benchmark's ceiling: free-running env processes (no vector env between them)."""

import time

from psvs_sim.benchmarks.vector import _FreeRunners


def test_free_runners_report_the_span_of_their_common_block_and_leave():
    free = _FreeRunners(2, 5)
    try:
        t0 = time.monotonic()
        rate = free.block()
        wall = time.monotonic() - t0
    finally:
        free.close()
    # 2 x 5 steps over the span from the first start to the last end, which lies inside the
    # main process's wall time of the block (plus the queues' delivery)
    assert rate >= 2 * 5 / wall
    assert rate < 2 * 5 / 1e-4  # no span shorter than ten Servo steps could take
    assert not any(p.is_alive() for p in free.processes)
