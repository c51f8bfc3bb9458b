"""The GIL is released during the computations: two Python threads tessellating run in
parallel (each call single-threaded inside, so that two calls can use two cores).

Two measures: a pure-Python thread makes progress in the middle of a tessellation running in
another thread (with the GIL held it could not run at all there, whatever the machine's load),
and the wall time of two threads tessellating against one (serial would be 2x), printed as a
figure with the load average: a timing is never asserted (timings are noisy; the first measure
is the proof)."""

import os
import threading
import time

import numpy as np
import pytest

import voronoi_quality as vq

N = 300_000


def _run(sets):
    """Tessellates each set in its own thread, started together; returns the wall time and
    each call's q_all."""
    spans = [None] * len(sets)
    quality = [None] * len(sets)
    barrier = threading.Barrier(len(sets))

    def work(k):
        barrier.wait()
        t0 = time.perf_counter()
        t = vq.tessellate(sets[k], (1000, 1000), threads=1)
        spans[k] = (t0, time.perf_counter())
        assert t.cell_count == N
        quality[k] = t.q_all

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(sets))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(spans)
    wall = max(s[1] for s in spans) - min(s[0] for s in spans)
    return wall, quality


def _load():
    try:
        return os.getloadavg()[0]
    except OSError:
        return 0.0


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_two_threads_at_once_give_the_serial_results(figures):
    rng = np.random.default_rng(7)
    sets = [rng.uniform(0, 999, (N, 2)) for _ in range(2)]
    _run(sets[:1])  # warm up
    best = None
    for _ in range(3):
        a, qa = _run(sets[:1])
        b, qb = _run(sets[1:])
        one = min(a, b)
        two, q = _run(sets)
        # The two calls at once give what each gives alone, to the bit.
        assert q == qa + qb
        m = (two / one, one, two)
        best = m if best is None or m[0] < best[0] else best
    ratio, one, two = best
    figures(
        f"GIL: tessellate {N} points per thread: one thread {one:.3f} s, two threads in parallel "
        f"{two:.3f} s, ratio {ratio:.2f} (serial: 2.0; a figure, not asserted) "
        f"(load average {_load():.2f} on {os.cpu_count()} cpus)"
    )


def test_python_runs_during_a_tessellation(figures):
    """A Python thread records a time stamp every 1000 increments while the main thread
    tessellates: stamps in the middle of the call prove the GIL was released (held, it would
    let no Python code run for the whole call)."""
    pts = np.random.default_rng(8).uniform(0, 999, (N, 2))
    vq.tessellate(pts, (1000, 1000), threads=1)
    stamps = []
    done = threading.Event()

    def count():
        k = 0
        while not done.is_set():
            k += 1
            if k % 1000 == 0:
                stamps.append(time.perf_counter())

    c = threading.Thread(target=count)
    c.start()
    time.sleep(0.05)
    t0 = time.perf_counter()
    vq.tessellate(pts, (1000, 1000), threads=1)
    t1 = time.perf_counter()
    done.set()
    c.join()
    d = t1 - t0
    # The middle of the call, well away from its entry and exit (GIL switches take 5 ms).
    lo, hi = t0 + 0.02 + 0.1 * d, t1 - 0.02 - 0.1 * d
    inside = sum(lo <= s <= hi for s in stamps)
    figures(f"GIL: {inside} thousand Python increments in the middle {hi - lo:.3f} s of a {d:.3f} s tessellation")
    assert hi - lo > 0.05
    assert inside >= 10, inside


def test_study_releases_the_gil():
    # A Python thread keeps counting while a study runs in another one.
    img = vq.load_image(os.path.join(os.path.dirname(__file__), "..", "..", "tests", "data", "camera.png"))
    ticks = [0]
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks[0] += 1

    c = threading.Thread(target=count)
    c.start()
    t0 = time.perf_counter()
    vq.study(img, generators=["keypoint"], centroidal=[0])
    dt = time.perf_counter() - t0
    done.set()
    c.join()
    # With the GIL held for the whole study the counter would barely move.
    assert ticks[0] > 1000 * dt, (ticks[0], dt)
