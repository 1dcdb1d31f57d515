"""Benchmark: the default averaging-error study (issue 3 target: under 20 s on 2 cores).

Side by side in one run: the toolkit's study (`sourceseek averaging`: 8 omega0 from 3 to
300 rad/s, T = 30 s, one initial condition, each full loop integrated twice for the solver
check, plus both averaged models) against a baseline a user would write for the full-loop
part alone: `scipy.integrate.solve_ivp(..., method="RK45", rtol=1e-9, atol=1e-11)` with the
right-hand side lambdified from the same symbolic model. Prints the times and, last,
`study_s=<t> baseline_full_loops_s=<t> ratio=<r>`.

With ``--map`` it also times the validity map (`sourceseek averaging --map`: 12 x 12 cells
of (k2 a, omega0), T = 4 s, all five models) unbatched (every integration alone on CVODES,
as before the map was batched) and batched (each omega0 column's full loops as one
compiled DOP853 batch, every model derived once), after warming both on a 2 x 1 map, and
prints, before the last line, `map_<n>x<n>_unbatched_s=<t> batched_s=<t> ratio=<r>
max_abs_difference_m=<d>`. Measured once each on the shared 2-core machine (CLI, fresh
processes, 2026-12-18): 194.9 s unbatched, 26.2 s batched (7.4x); largest difference of
any cell's error 4.5e-6 m.

Run: python benchmarks/bench_averaging.py [--reading washout_init=steady] [--map [--map-size N]]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from sourceseek.api import resolve_setup
from sourceseek.codegen import generate as codegen
from sourceseek.core.readings import parse_reading_assignments
from sourceseek.studies.averaging_error import DEFAULT_OMEGA0, averaging_error_sweep
from sourceseek.symbolic import averaging


def baseline(reading, T=30.0):
    setup = resolve_setup("esc", "quadratic", reading=reading)
    loop = averaging.with_position_integrals(setup.loop)
    args = [loop.time, *loop.states, *loop.parameters]
    f = codegen.numpy_function(list(loop.rhs), args)
    comp = codegen.compile_closed_loop(loop)
    total, done = 0.0, 0
    for w in DEFAULT_OMEGA0:
        vals = dict(setup.params.values, omega0=w)
        p = comp.parameter_vector(vals)
        x0 = comp.initial_state((-7.0, 6.0, math.radians(90.0)), p)
        t0 = time.perf_counter()
        sol = solve_ivp(lambda t, x, p=p: f(t, *x, *p), (0, T + 2 * math.pi / w), x0, method="RK45",
                        rtol=1e-9, atol=1e-11)
        total += time.perf_counter() - t0
        done += sol.status == 0
        print(f"  baseline omega0 = {w:8.3f}: {time.perf_counter() - t0:7.2f} s, "
              f"status {sol.status}")
    return total, done


def map_line(n: int) -> str:
    """Time the n x n validity map unbatched, then batched; the comparison line."""
    from sourceseek.studies.averaging_map import DEFAULT_K2A, DEFAULT_MAP_OMEGA0, validity_map

    for batched in (False, True):  # warm the derivations and the compiled kernels
        validity_map(k2a=(0.6, 3.0), omega0=(50.0,), T=0.5, batched=batched)
    k2a, omega0, T = DEFAULT_K2A[:n], DEFAULT_MAP_OMEGA0[:n], 4.0
    t0 = time.perf_counter()
    slow = validity_map(batched=False, k2a=k2a, omega0=omega0, T=T)
    t_slow = time.perf_counter() - t0
    t0 = time.perf_counter()
    fast = validity_map(batched=True, k2a=k2a, omega0=omega0, T=T)
    t_fast = time.perf_counter() - t0
    diff = max((abs(x - y) for m in slow.models for rs, rf in zip(slow.errors[m], fast.errors[m],
                                                                  strict=True)
                for x, y in zip(rs, rf, strict=True) if x is not None and y is not None),
               default=0.0)
    return (f"map_{n}x{n}_unbatched_s={t_slow:.2f} batched_s={t_fast:.2f} "
            f"ratio={t_slow / t_fast:.1f} max_abs_difference_m={diff:.2g}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reading", action="append", default=["washout_init=steady"])
    ap.add_argument("--map", action="store_true",
                    help="also time the validity map unbatched and batched (minutes)")
    ap.add_argument("--map-size", type=int, default=12, metavar="N",
                    help="the map's grid: the first N of the 12 default k2 a and omega0")
    args = ap.parse_args()
    rd = parse_reading_assignments(args.reading[-1:])
    averaging_error_sweep(omega0=(50.0,), T=1.0, reading=rd)  # warm the symbolic caches
    t0 = time.perf_counter()
    res = averaging_error_sweep(reading=rd)
    study = time.perf_counter() - t0
    print(f"study: {study:.2f} s; order_corrected = {res.order_corrected:.4f}, "
          f"order_paper_tail = {res.order_paper_tail:.4f}")
    with np.errstate(all="ignore"):
        base, ok = baseline(rd)
    print(f"baseline (full loops only, {ok} of {len(DEFAULT_OMEGA0)} finished): {base:.2f} s")
    if args.map:
        print(map_line(args.map_size))
    print(f"study_s={study:.2f} baseline_full_loops_s={base:.2f} ratio={base / study:.1f}")


if __name__ == "__main__":
    main()
