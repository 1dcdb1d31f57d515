"""Benchmark: the default averaging-error study (issue 3 target: under 20 s on 2 cores).

Side by side in one run: the toolkit's study (`sourceseek averaging`: 8 omega0 from 3 to
300 rad/s, T = 30 s, one initial condition, each full loop integrated twice for the solver
check, plus both averaged models) against a baseline a user would write for the full-loop
part alone: `scipy.integrate.solve_ivp(..., method="RK45", rtol=1e-9, atol=1e-11)` with the
right-hand side lambdified from the same symbolic model. Prints the times and, last,
`study_s=<t> baseline_full_loops_s=<t> ratio=<r>`.

Run: python benchmarks/bench_averaging.py [--reading washout_init=steady]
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reading", action="append", default=["washout_init=steady"])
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
    print(f"study_s={study:.2f} baseline_full_loops_s={base:.2f} ratio={base / study:.1f}")


if __name__ == "__main__":
    main()
