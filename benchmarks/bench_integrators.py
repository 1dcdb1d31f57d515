"""The toolkit's integrators against SciPy's RK45, side by side in one run.

What a user would write: ``scipy.integrate.solve_ivp(rhs, ..., method="RK45",
rtol=1e-6)`` with a plain Python right-hand side (below, checked against the
generated one at seeded points). Against it, the toolkit's compiled DOP853
(``integrate(..., method="dop853")``) with the same tolerances, on the ESC loop
of Sec. V (quadratic map, a = 0.2, h = 3, C = 0.5, k1 = 1, k2 = 20):

(a) one trajectory, omega0 = 100 rad/s, T = 3500 s, from (-7, 6, 90 deg),
    3501 samples (default reading);
(b) 100 seeded random initial conditions (positions uniform in the disc of
    radius 10 m, headings uniform), omega0 = 10 rad/s, T = 50 s, 501 samples,
    reading washout_init=steady (with the default reading 9 of the 100 starts
    escape to infinity in finite time, and RK45 then creeps for minutes).

Errors are the largest position error [m] over the samples against a
tight-tolerance reference (DOP853 at rtol 1e-12, atol 1e-14, itself checked
against CVODES-Adams at 1e-12 over the first 100 s). Times are wall-clock [s]
on this machine: the toolkit's the median of 5 runs (compiled code cached),
RK45's one run. Also timed: the command ``sourceseek simulate --law esc
--field quadratic --ic -7 6 90 --set omega0=100 --T 3500 --samples 3501
--json`` as one process (start-up, the default tolerances and error estimate
included), its position error against the same reference. And ns per step
and per right-hand-side evaluation against a plain compiled RK4 of the same
right-hand side (C loop, library sin/cos).

The last line is ``speedup_single=<x> speedup_batch=<y> error_single=<m>
error_batch=<m>``.

Usage: ``python benchmarks/bench_integrators.py``
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from sourceseek.api import resolve_setup
from sourceseek.numeric import integrators
from sourceseek.numeric.simulate import integrate, integrate_batch

IC = (-7.0, 6.0, 90.0)
T_SINGLE, N_SINGLE = 3500.0, 3501
T_BATCH, N_BATCH, B = 50.0, 501, 100
SEED = 20261212
REPS = 5


def user_rhs(a, h, C1, C2, w, k1, k2):
    """The ESC closed loop as a user would type it (Sec. III.B, eq. ESC_control_laws)."""

    def rhs(t, x):
        z1, z2, th, eta = x
        J = -z1 * z1 - z2 * z2
        D = J - eta
        s, c = math.sin(w * t), math.cos(w * t)
        g1 = C1 * D * s + a * w * c
        g2 = -C2 * D * c + a * w * s
        ct, st = math.cos(th), math.sin(th)
        u = k1 * (ct * g1 + st * g2)
        om = -k2 * (-ct * g2 + st * g1)
        return [u * ct, u * st, om, h * (J - eta)]

    return rhs


def check_user_rhs(compiled, p, rhs) -> float:
    """Largest relative difference between the user's and the generated f at seeded points."""
    rng = np.random.default_rng(SEED)
    worst = 0.0
    for _ in range(64):
        x = rng.uniform(-10, 10, 4)
        t = rng.uniform(0, 100)
        a = np.asarray(rhs(t, x))
        b = compiled.rhs(t, x, p)
        worst = max(worst, float(np.max(np.abs(a - b) / (1 + np.abs(b)))))
    return worst


def pos_err(X, R) -> float:
    """Largest position error [m] over samples (and members); NaN rows ignored."""
    d = np.hypot(X[..., 0] - R[..., 0], X[..., 1] - R[..., 1])
    return float(np.nanmax(d))


def timed(fn, reps):
    out, ts = None, []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, statistics.median(ts), ts


def rk45(rhs, x0, T, tgrid):
    sol = solve_ivp(rhs, (0.0, T), x0, method="RK45", rtol=1e-6, atol=1e-6, t_eval=tgrid)
    if sol.status != 0:
        raise RuntimeError(f"RK45 failed: {sol.message}")
    return sol.y.T, sol.nfev


def main() -> int:
    t_start = time.perf_counter()
    rows = []

    # ---------------- (a) one trajectory, omega0 = 100 ----------------
    sa = resolve_setup("esc", "quadratic", set_values={"omega0": 100.0})
    ca_ = sa.compiled
    va = dict(sa.params.values)
    pa = ca_.parameter_vector(va)
    x0a = ca_.initial_state((IC[0], IC[1], math.radians(IC[2])), pa)
    rhs_a = user_rhs(va["a"], va["h"], va["C_z1"], va["C_z2"], va["omega0"], va["k1"], va["k2"])
    mism = check_user_rhs(ca_, pa, rhs_a)
    assert mism < 1e-12, f"the user's right-hand side differs from the model's ({mism:g})"
    integrate(ca_, IC, va, 1.0, samples=3, method="dop853")  # compile or load once
    tg_a = np.linspace(0.0, T_SINGLE, N_SINGLE)

    ref_a = integrate(ca_, IC, va, T_SINGLE, samples=N_SINGLE, method="dop853", rtol=1e-12,
                      atol=1e-14, max_steps=10**7).x
    # the reference, checked against SUNDIALS over the first 100 s
    F = ca.integrator("F", "cvodes", {"x": ca_.x, "p": ca_.p, "t": ca_.t, "ode": ca_.ode}, 0.0,
                      tg_a[1:101], {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 10**8,
                                    "linear_multistep_method": "adams",
                                    "nonlinear_solver_iteration": "functional"})
    cv = np.vstack([x0a, np.asarray(F(x0=x0a, p=pa)["xf"]).T])
    ref_check = pos_err(cv, ref_a[:101])

    t0 = time.perf_counter()
    X_rk45, nfev = rk45(rhs_a, list(x0a), T_SINGLE, tg_a)
    t_rk45_a = time.perf_counter() - t0
    e_rk45_a = pos_err(X_rk45, ref_a)
    rows.append(("(a) scipy RK45, Python rhs", "1e-6", t_rk45_a, e_rk45_a, f"{nfev} rhs"))

    tr, t_dop_a, _ = timed(lambda: integrate(ca_, IC, va, T_SINGLE, samples=N_SINGLE,
                                             method="dop853", rtol=1e-6, atol=1e-6), REPS)
    e_dop_a = pos_err(tr.x, ref_a)
    rows.append(("(a) toolkit dop853", "1e-6", t_dop_a, e_dop_a,
                 f"{tr.solver['n_steps']} steps, {tr.solver['n_rejected']} rejected"))

    trd, t_def_a, _ = timed(lambda: integrate(ca_, IC, va, T_SINGLE, samples=N_SINGLE,
                                              method="dop853"), 3)
    rows.append(("(a) toolkit dop853, default tol", "1e-8/1e-10", t_def_a, pos_err(trd.x, ref_a),
                 f"{trd.solver['n_steps']} steps"))
    tre, t_est_a, _ = timed(lambda: integrate(ca_, IC, va, T_SINGLE, samples=N_SINGLE,
                                              method="dop853", error_estimate=True), 1)
    rows.append(("(a) ... with error estimate", "1e-8/1e-10", t_est_a, pos_err(tre.x, ref_a),
                 f"estimate {tre.solver['error_estimate_position_m']:.2g} m"))

    cli, t_cli = run_cli(ca_)
    rows.append(("(a) CLI: sourceseek simulate ... --json", "1e-8/1e-10", t_cli,
                 pos_err(cli, ref_a), "one process, start-up and estimate included"))

    t0 = time.perf_counter()
    trc = integrate(ca_, IC, va, T_SINGLE, samples=N_SINGLE, method="cvodes", rtol=1e-6,
                    atol=1e-6, max_steps=10**6)
    rows.append(("(a) CasADi CVODES (interpreted)", "1e-6", time.perf_counter() - t0,
                 pos_err(trc.x, ref_a), f"{trc.solver['n_steps']} steps"))

    # ---------------- (b) 100 initial conditions, omega0 = 10 ----------------
    sb = resolve_setup("esc", "quadratic", reading={"washout_init": "steady"})
    cb = sb.compiled
    vb = dict(sb.params.values)
    pb = cb.parameter_vector(vb)
    rng = np.random.default_rng(SEED)
    r = 10.0 * np.sqrt(rng.uniform(0, 1, B))
    phi = rng.uniform(0, 2 * np.pi, B)
    ics = np.column_stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(0, 360, B)])
    tg_b = np.linspace(0.0, T_BATCH, N_BATCH)
    rhs_b = user_rhs(vb["a"], vb["h"], vb["C_z1"], vb["C_z2"], vb["omega0"], vb["k1"], vb["k2"])
    assert check_user_rhs(cb, pb, rhs_b) < 1e-12
    integrate(cb, ics[0], vb, 1.0, samples=3, method="dop853")
    ref_b = integrate_batch(cb, ics, vb, T_BATCH, samples=N_BATCH, rtol=1e-12, atol=1e-14,
                            max_steps=10**7)
    assert not ref_b.failures, "the reference batch failed"
    t0 = time.perf_counter()
    X_rk = np.empty((B, N_BATCH, 4))
    nfev_b = 0
    for i in range(B):
        x0 = cb.initial_state((ics[i, 0], ics[i, 1], math.radians(ics[i, 2])), pb)
        X_rk[i], nf = rk45(rhs_b, list(x0), T_BATCH, tg_b)
        nfev_b += nf
    t_rk45_b = time.perf_counter() - t0
    e_rk45_b = pos_err(X_rk, ref_b.x)
    rows.append(("(b) scipy RK45, Python rhs, loop", "1e-6", t_rk45_b, e_rk45_b,
                 f"{nfev_b} rhs"))
    bt, t_dop_b, _ = timed(lambda: integrate_batch(cb, ics, vb, T_BATCH, samples=N_BATCH,
                                                   rtol=1e-6, atol=1e-6), REPS)
    assert not bt.failures
    e_dop_b = pos_err(bt.x, ref_b.x)
    nthreads = integrators.default_threads()
    rows.append((f"(b) toolkit dop853 batch, {nthreads} threads", "1e-6", t_dop_b, e_dop_b,
                 f"{int(np.sum(bt.solver['n_steps']))} steps"))
    b1, t_dop_b1, _ = timed(lambda: integrate_batch(cb, ics, vb, T_BATCH, samples=N_BATCH,
                                                    rtol=1e-6, atol=1e-6, threads=1), 3)
    rows.append(("(b) toolkit dop853 batch, 1 thread", "1e-6", t_dop_b1, pos_err(b1.x, ref_b.x),
                 ""))
    def rk4f():
        return integrate_batch(cb, ics, vb, T_BATCH, samples=N_BATCH, method="rk4-fixed",
                               rtol=1e-6, atol=1e-6)

    rk4f()  # compile the step-doubling variants once
    b4, t_rk4f_b, _ = timed(rk4f, 1)
    rows.append(("(b) toolkit rk4-fixed (CasADi mapaccum)", "1e-6 (doubling)", t_rk4f_b,
                 pos_err(b4.x, ref_b.x), f"{b4.solver['steps_per_sample']} steps/sample"))

    # ---------------- ns per step: the machine's practical limit ----------------
    plain = integrators.kernel_for(ca_, trig_mode="call")
    fast = integrators.kernel_for(ca_)
    nsub = 100
    res_p, t_plain, _ = timed(lambda: plain.run(x0a[None], pa[None], tg_a, scheme="rk4",
                                                nsub=nsub), 3)
    res_f, t_frk4, _ = timed(lambda: fast.run(x0a[None], pa[None], tg_a, scheme="rk4",
                                              nsub=nsub), 3)
    n_rk4 = int(res_p.n_steps[0])
    ns_plain = t_plain / n_rk4 * 1e9
    ns_frk4 = t_frk4 / n_rk4 * 1e9
    res_d, t_d, _ = timed(lambda: fast.run(x0a[None], pa[None], tg_a, rtol=1e-6, atol=1e-6),
                          REPS)
    ns_dop = t_d / int(res_d.n_steps[0]) * 1e9
    ns_dop_rhs = t_d / int(res_d.n_rhs[0]) * 1e9
    _, t_mapacc, _ = timed(lambda: mapaccum_rk4(ca_, x0a, pa, nsub, N_SINGLE - 1), 3)
    ns_mapacc = t_mapacc / n_rk4 * 1e9

    # ---------------- each operation-saving change, measured on (a) ----------------
    ablation = []
    variants = [("plain: library sin/cos per stage, theta unwrapped", "call", None),
                ("+ theta bounded (sin/cos calls per stage)", "stage", None),
                ("+ sin/cos by rotation, 4-bit steps, cached dither", "rotation", None),
                ("  same, SciPy's step control (beta = 0)", "rotation", 0.0)]
    for label, mode, beta in variants:
        kern = integrators.kernel_for(ca_, trig_mode=mode)
        res, t_v, _ = timed(lambda k=kern, b=beta: k.run(x0a[None], pa[None], tg_a, rtol=1e-6,
                                                         atol=1e-6, beta=b), 3)
        ablation.append((label, t_v, int(res.n_steps[0]), int(res.n_rejected[0]),
                         pos_err(res.x[0], ref_a)))

    speedup_single = t_rk45_a / t_dop_a
    speedup_batch = t_rk45_b / t_dop_b

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, NumPy {np.__version__}, CasADi {ca.__version__}")
    print(f"user rhs vs generated rhs: max relative difference {mism:.1e}; reference "
          f"(dop853 rtol 1e-12) vs CVODES-Adams rtol 1e-12 over 100 s: {ref_check:.1e} m")
    print()
    print(f"{'run':44s} {'rtol':>16s} {'wall [s]':>9s} {'speedup':>8s} {'pos. error [m]':>15s}  "
          "notes")
    for name, tol, t, e, note in rows:
        base = t_rk45_a if name.startswith("(a)") else t_rk45_b
        print(f"{name:44s} {tol:>16s} {t:9.4f} {base / t:8.1f} {e:15.3e}  {note}")
    print()
    print(f"ns per step, omega0 = 100 (one core): plain compiled RK4 (library sin/cos) "
          f"{ns_plain:.0f} ns = {ns_plain / 4:.0f} ns per rhs; toolkit RK4 kernel (rotations) "
          f"{ns_frk4:.0f} ns ({ns_frk4 / ns_plain:.2f}x plain); toolkit rk4-fixed CasADi "
          f"mapaccum {ns_mapacc:.0f} ns ({ns_mapacc / ns_plain:.2f}x plain)")
    print("each change on (a), dop853 at rtol 1e-6 (kernel only, median of 3):")
    for label, t_v, n_st, n_rej, e_v in ablation:
        print(f"  {label:52s} {t_v:8.4f} s {n_st:8d} steps {n_rej:7d} rejected  "
              f"error {e_v:.3e} m")
    print(f"toolkit dop853: {ns_dop:.0f} ns per step of 12 stages = {ns_dop_rhs:.0f} ns per rhs "
          f"evaluation ({ns_dop_rhs / (ns_plain / 4):.2f}x the plain RK4's)")
    ok_a = e_dop_a <= e_rk45_a
    ok_b = e_dop_b <= e_rk45_b
    print(f"accuracy no worse than RK45: single {'yes' if ok_a else 'NO'}, batch "
          f"{'yes' if ok_b else 'NO'}; targets speedup_single >= 150: "
          f"{'met' if speedup_single >= 150 else 'NOT met'}, speedup_batch >= 300: "
          f"{'met' if speedup_batch >= 300 else 'NOT met'}; benchmark took "
          f"{time.perf_counter() - t_start:.0f} s")
    print(f"speedup_single={speedup_single:.1f} speedup_batch={speedup_batch:.1f} "
          f"error_single={e_dop_a:.3g} error_batch={e_dop_b:.3g}")
    return 0


CLI = ["simulate", "--law", "esc", "--field", "quadratic", "--ic", "-7", "6", "90", "--set",
       "omega0=100", "--T", "3500", "--samples", "3501", "--json"]


def run_cli(compiled):
    """The Done-means command of issue 9, as a user runs it (warm cache): (X, wall [s])."""
    import json
    import subprocess

    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "sourceseek.cli", *CLI], capture_output=True,
                         text=True, check=True)
    wall = time.perf_counter() - t0
    d = json.loads(out.stdout)
    X = np.column_stack([d[k] for k in compiled.state_names])
    return X, wall


def mapaccum_rk4(compiled, x0, p, nsub, intervals):
    """The toolkit's CasADi RK4 (mapaccum, compiled) over `intervals` samples of 1 s."""
    from sourceseek.codegen.generate import compiled_function
    from sourceseek.numeric.simulate import RK4_CHUNK

    F = compiled_function(integrators.rk4_casadi(compiled, nsub, RK4_CHUNK))
    xw, turns = x0.copy(), np.zeros(1)
    for k in range(0, intervals, RK4_CHUNK):
        xw, turns, _ = F(xw, turns, float(k), 1.0, p)
    return xw


if __name__ == "__main__":
    sys.exit(main())
