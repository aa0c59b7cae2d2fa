"""How fast the track assist is. Run: ``.venv/bin/python benchmarks/assist_speed.py``.

Each section prints its own measurements; ``main()`` runs them in order (``--quick`` runs
fewer cases, ``--only NAME`` one section). Timings are wall-clock (``perf_counter``) with the
process's CPU time beside them, since the machine may be shared.

Sections:

- ``solver``: ``assist.shortest_path.solve`` against a plain heapq Dijkstra over the same full
  graph (every pixel of frame i joined to every pixel of frame i + 1) on 90x160 flow with
  30-frame gaps, where Dijkstra still finishes in seconds (at 1080p its graph has 4e12 edges
  per frame pair, so it cannot be run there); then the solver alone on 1920x1080 flow with
  100-frame gaps, the target being p95 under 50 ms, and again as the service runs it, cut
  off at ``assist.track.MAX_SOLVE_SECONDS``.
"""

from __future__ import annotations

import argparse
import heapq
import time
from collections.abc import Callable
from unittest import mock

import numpy as np

from assist import shortest_path
from assist.shortest_path import SearchTooLarge, solve
from assist.track import MAX_SOLVE_SECONDS


def synthetic_flow(seed: int, n: int, height: int, width: int, noise: float) -> np.ndarray:
    """``[n, height, width, 2]`` float32 flow of a plausible video: a camera that pans (a few
    px/frame), zooms and rolls smoothly, two elliptical objects moving on their own, and
    per-pixel Gaussian estimation noise of ``noise`` px."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:height, 0:width].astype(np.float32)
    cx, cy = cols - width / 2, rows - height / 2
    pan = rng.normal(0.0, 2.5, 2)
    zoom, roll = rng.normal(0.0, 1e-3), rng.normal(0.0, 5e-4)
    objects = [
        (rng.uniform(0, width), rng.uniform(0, height), rng.uniform(0.05, 0.15) * width,
         rng.uniform(0.05, 0.15) * height, rng.normal(0.0, 4.0, 2))
        for _ in range(2)
    ]  # fmt: skip
    flow = np.empty((n, height, width, 2), dtype=np.float32)
    for k in range(n):
        pan += rng.normal(0.0, 0.3, 2)
        zoom += rng.normal(0.0, 1e-4)
        roll += rng.normal(0.0, 5e-5)
        fx = pan[0] + zoom * cx - roll * cy
        fy = pan[1] + zoom * cy + roll * cx
        for i, (ox, oy, ax, ay, velocity) in enumerate(objects):
            inside = ((cols - ox) / ax) ** 2 + ((rows - oy) / ay) ** 2 < 1.0
            fx[inside], fy[inside] = velocity
            objects[i] = (ox + velocity[0], oy + velocity[1], ax, ay, velocity)
        flow[k, ..., 0] = fx + rng.normal(0.0, noise, fx.shape)
        flow[k, ..., 1] = fy + rng.normal(0.0, noise, fy.shape)
    return flow


def cases(flow: np.ndarray, n_cases: int, gap: int, click_error: float, seed: int) -> list:
    """Random start pixels whose flow-propagated track stays in view for ``gap`` frames (the
    assist runs between two visible keyframes); the end is where nearest-pixel flow carries
    the start, moved by up to ``click_error`` px (an annotator correcting drift)."""
    rng = np.random.default_rng(seed)
    n_flows, height, width, _ = flow.shape
    out = []
    while len(out) < n_cases:
        t0 = int(rng.integers(0, n_flows - gap + 1))
        x, y = float(rng.integers(width)), float(rng.integers(height))
        start = (t0, int(x), int(y))
        for k in range(t0, t0 + gap):
            x, y = x + flow[k, round(y), round(x), 0], y + flow[k, round(y), round(x), 1]
            if not (0 <= round(x) < width and 0 <= round(y) < height):
                break
        else:
            angle, radius = rng.uniform(0, 2 * np.pi), click_error * np.sqrt(rng.uniform())
            col, row = round(x + radius * np.cos(angle)), round(y + radius * np.sin(angle))
            if 0 <= col < width and 0 <= row < height:
                out.append((start, (t0 + gap, col, row)))
    return out


def dijkstra(flow: np.ndarray, start: tuple, end: tuple) -> float:
    """The baseline: plain Dijkstra with a heapq over the full layered graph; the out-edges of a
    settled node (all pixels of the next frame) are relaxed in one numpy expression."""
    _, height, width, _ = flow.shape
    rows, cols = (a.ravel().astype(np.float64) for a in np.mgrid[0:height, 0:width])
    dist = {k: np.full(height * width, np.inf) for k in range(start[0], end[0] + 1)}
    source, target = start[2] * width + start[1], end[2] * width + end[1]
    dist[start[0]][source] = 0.0
    heap = [(0.0, start[0], source)]
    while heap:
        d, k, i = heapq.heappop(heap)
        if d > dist[k][i]:
            continue
        if k == end[0]:
            return d
        fx, fy = flow[k, i // width, i % width].astype(np.float64)
        gx, gy = cols[i] + fx, rows[i] + fy
        nd = d + (cols - gx) ** 2 + (rows - gy) ** 2
        if k + 1 == end[0]:  # the last frame's only node is the end
            nd[np.arange(nd.size) != target] = np.inf
        better = np.flatnonzero(nd < dist[k + 1])
        nd = nd[better]
        dist[k + 1][better] = nd
        for j, value in zip(better.tolist(), nd.tolist(), strict=True):
            heapq.heappush(heap, (value, k + 1, j))
    raise AssertionError("the end is always reachable")


def timed(fn: Callable[..., object], *args: object) -> tuple[object, float, float]:
    """``fn(*args)``, its wall-clock time and the process's CPU time, in seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn(*args)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def summary(label: str, wall: list[float], cpu: list[float]) -> None:
    w, c = np.array(wall) * 1e3, np.array(cpu) * 1e3
    print(
        f"  {label:<34} n={len(w):<3} wall p50 {np.median(w):8.1f} ms  p95 "
        f"{np.percentile(w, 95):8.1f} ms  max {w.max():8.1f} ms | cpu p50 {np.median(c):8.1f}"
        f" ms  p95 {np.percentile(c, 95):8.1f} ms"
    )


def dijkstra_ratio(quick: bool) -> float:
    """How many times faster ``solve`` is than the heapq Dijkstra (median wall time) on 90x160
    flow with 30-frame gaps, where both run; prints both and checks that the costs agree."""
    print("-- vs plain heapq Dijkstra on the full graph: 90x160 flow, 30-frame gaps --")
    flow = synthetic_flow(1, 40, 90, 160, noise=0.1)
    problems = cases(flow, 3 if quick else 8, gap=30, click_error=5.0, seed=2)
    walls: dict[str, list[float]] = {"dijkstra": [], "solve": []}
    cpus: dict[str, list[float]] = {"dijkstra": [], "solve": []}
    for start, end in problems:
        expected, wall, cpu = timed(dijkstra, flow, start, end)
        walls["dijkstra"].append(wall)
        cpus["dijkstra"].append(cpu)
        solve(flow, start, end)  # warm
        (_, cost), wall, cpu = timed(solve, flow, start, end)
        walls["solve"].append(wall)
        cpus["solve"].append(cpu)
        if not np.isclose(cost, expected, rtol=1e-6, atol=1e-9):
            raise AssertionError(f"solve gave {cost}, Dijkstra {expected} for {start} -> {end}")
    summary("heapq Dijkstra", walls["dijkstra"], cpus["dijkstra"])
    summary("solve", walls["solve"], cpus["solve"])
    ratio = np.median(walls["dijkstra"]) / np.median(walls["solve"])
    print(f"  solve is {ratio:.0f}x faster than Dijkstra (median wall); costs agree on all cases")
    return float(ratio)


def solver_section(quick: bool) -> None:
    print("== solver: assist.shortest_path.solve (exact) ==")
    dijkstra_ratio(quick)
    print("-- solver alone: 1920x1080 flow, 100-frame gaps --")
    for noise, click_error in ((0.1, 10.0), (0.25, 10.0), (0.1, 25.0)):
        flow = synthetic_flow(3, 101, 1080, 1920, noise=noise)
        problems = cases(flow, 8 if quick else 30, gap=100, click_error=click_error, seed=4)
        solve(flow, *problems[0])  # warm
        wall, cpu, capped_wall, capped_cpu, cut, states = [], [], [], [], 0, []
        for start, end in problems:
            _, w, c = timed(solve, flow, start, end)
            wall.append(w)
            cpu.append(c)
            states.append(kept_states(flow, start, end))
            was_cut, w, c = timed(capped, flow, start, end)
            capped_wall.append(w)
            capped_cpu.append(c)
            cut += bool(was_cut)
        summary(f"noise {noise} px, click error {click_error:.0f} px", wall, cpu)
        label = f"  the same, cut off at {MAX_SOLVE_SECONDS:g} s ({cut} cut)"
        summary(label, capped_wall, capped_cpu)
        per_state = np.array(cpu) / np.array(states) * 1e9
        print(
            f"    states kept by the search: p50 {np.median(states):,.0f}  p95 "
            f"{np.percentile(states, 95):,.0f}  max {max(states):,}; cpu per state p50 "
            f"{np.median(per_state):.0f} ns"
        )


def kept_states(flow: np.ndarray, start: tuple, end: tuple) -> int:
    """How many (frame, pixel) states the exact search kept, over all its passes: every one
    of them had its flow read once, and all with a cost-to-come below the optimum must be
    (the module docstring says why), so this is the work no exact search can skip. Counted
    by wrapping the reader the forward passes call once per frame with the kept pixels."""
    count = 0
    read = shortest_path._FlowFrames.targets

    def counting(frames: object, k: int, cols: np.ndarray, rows: np.ndarray) -> object:
        nonlocal count
        count += cols.size
        return read(frames, k, cols, rows)

    with mock.patch.object(shortest_path._FlowFrames, "targets", counting):
        solve(flow, start, end)
    return count


def capped(flow: np.ndarray, start: tuple, end: tuple) -> bool:
    """The search as the service runs it (the band's path once ``MAX_SOLVE_SECONDS`` have
    passed); whether it was cut off."""
    try:
        solve(flow, start, end, max_seconds=MAX_SOLVE_SECONDS)
    except SearchTooLarge:
        return True
    return False


SECTIONS: dict[str, Callable[[bool], None]] = {"solver": solver_section}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer cases per measurement")
    parser.add_argument("--only", choices=sorted(SECTIONS), help="run one section")
    args = parser.parse_args()
    for name, section in SECTIONS.items():
        if args.only in (None, name):
            section(args.quick)


if __name__ == "__main__":
    main()
