"""Long calls release the GIL, so Python threads (and two renders) run concurrently."""

import sys
import threading

import pistex
from conftest import GRAVEL


def count_during(call):
    """How many times the main thread's loop advanced while `call` ran on a worker thread.

    Not a timing test: the worker reads the main thread's counter right before and right after
    the call. Were the GIL held for the whole call, the main thread could not execute a single
    bytecode in between, except in the switch interval before the call started (set to 0.1 ms
    here, so a few thousand iterations at most); with the GIL released it runs for the whole
    call (millions of iterations for a call of a fraction of a second)."""
    counter = [0]
    span = {}
    done = threading.Event()

    def worker():
        span["before"] = counter[0]
        call()
        span["after"] = counter[0]
        done.set()

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    try:
        thread = threading.Thread(target=worker)
        thread.start()
        while not done.is_set():
            counter[0] += 1
        thread.join()
    finally:
        sys.setswitchinterval(old)
    return span["after"] - span["before"]


def test_render_releases_the_gil(gravel):
    # Measured: about 6 million iterations during a 2048² render on 2 cores; 2e5 is ~40
    # switch intervals' worth of iterations at this loop's speed.
    assert count_during(lambda: gravel.render(2048, 2048)) > 200_000


def test_analysis_releases_the_gil():
    # One analysis of the 512² gravel photo takes about 0.1 s on 2 cores, which gave 185 000
    # iterations once, too close to the bar; five of them run long enough that a released GIL
    # clears it several times over, while a held one would still give a few thousand.
    assert count_during(lambda: [pistex.analyze(GRAVEL, seed=s) for s in range(11, 16)]) > 200_000
