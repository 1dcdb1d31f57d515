"""Compiled integrators: a Dormand-Prince 8(5,3) stepper and fixed-step RK4 in C.

The right-hand side is the CasADi SX form that :mod:`sourceseek.codegen.generate`
generates from the symbolic model; it is emitted as C, joined to a small
driver written here, compiled once with the system C compiler and loaded with
:mod:`ctypes` (the library is cached on disk, keyed by its source and the
compiler options, so a second run compiles nothing). A call releases the GIL,
so a batch runs on several cores with threads.

Adaptive scheme
    The embedded pair of Dormand and Prince, DOP853 (12 stages, order 8, error
    estimators of orders 5 and 3), with the coefficients, error norm
    ``|h| e5^2 / sqrt((e5^2 + 0.01 e3^2) n)``, safety 0.9, factors clipped to
    [0.2, 10], no growth right after a rejection and the initial step of
    :func:`scipy.integrate.solve_ivp` (``method="DOP853"``), and three
    measured changes: Hairer's Lund stabilization of the step control
    (:data:`DOP853_BETA`; at the stability boundary SciPy's control rejects
    every second step), steps rounded down to 4 significant bits (so that the
    dither's rotations of a step size are computed once and reused), and each
    sample time hit by a step (the step is shortened to it; the proposal made
    before is kept). Measured against dense output (SciPy's way), landing on
    the samples took fewer evaluations on the benchmarks and was more
    accurate at loose tolerances.
Fixed-step scheme
    The classical RK4 with ``nsub`` equal steps per sample interval (and
    :func:`rk4_casadi`, the same in CasADi with ``mapaccum``).

Fewer operations where the maths allows (each measured in ``benchmarks/``):

* **Angles kept bounded.** A state that enters f only through its sine and
  cosine (the heading theta) is wrapped into [-pi, pi] after every step and
  the whole turns are counted apart; the output adds them back, so theta is
  returned unwrapped. Its error is measured against ``atol + rtol pi``:
  unwrapped, theta ~ omega0 t makes ``rtol |theta|`` grow without bound and
  the control of the heading (and so of the position) meaningless over long
  horizons.
* **Sines and cosines by rotation.** ``sin``/``cos`` of the angles and of the
  dither phase ``w t`` are computed once per step; at each stage they are
  rotated by the stage increment d (``sin(b + d) = sin b cos d + cos b sin d``)
  with Taylor polynomials for ``sin d, cos d`` (|d| <= 2, truncation below
  3e-18, evaluated by Estrin's scheme: a short chain of dependent operations),
  falling back to the library call for larger d. The dither's rotations depend
  on the step size only and are cached.
* **Lanes.** A batch is integrated two members at a time per thread, stage by
  stage, so that the processor overlaps two independent chains of dependent
  operations; a member's arithmetic does not depend on its lane.

Failures stop the member with a status (blow-up, NaN, step-size collapse, too
much work, crossing a domain guard of the field), the last valid time and
state; the other members of a batch go on.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
.. [2] E. Hairer, S. P. Norsett, G. Wanner, "Solving Ordinary Differential
   Equations I", 2nd ed., Springer, 1993, Sec. II.5 and II.10 (DOP853).
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sourceseek.codegen.generate import C_FLAGS, build_shared_library, c_source, find_c_compiler

__all__ = [
    "DOP853_BETA",
    "DOP853_TABLEAU",
    "STATUS",
    "KernelResult",
    "KernelSpec",
    "StepperKernel",
    "default_threads",
    "kernel_for",
    "load_kernel",
]

#: Status codes of the C driver and the failure cause each stands for.
STATUS = {0: "ok", 1: "blow-up", 2: "nan", 3: "step-size-collapse", 4: "too-much-work",
          5: "singularity"}

#: Lund stabilization of the DOP853 step control (Hairer's ``BETA``). Measured
#: on the Sec. V ESC loop (benchmarks/bench_integrators.py): at omega0 = 100,
#: rtol = 1e-6 the step is limited by stability (the phase-locking rate
#: k2 a omega0) and SciPy's control (beta = 0) rejects every second step;
#: beta = 0.04 rejects 0.2% and takes 35% less time; at rtol = 1e-8 it takes
#: about 10% more steps for a 20% smaller error.
DOP853_BETA = 0.04

#: A state (other than an angle) whose magnitude exceeds this has escaped.
BLOW_UP_BOUND = 1e8

#: DOP853 Butcher tableau (Hairer's dop853.f, as in SciPy's DOP853): nodes c,
#: the rows of A (below the diagonal), weights b, and the coefficients e5, e3
#: of the order-5 and order-3 error estimators. Stage 13 (f at the new point)
#: has weight 0 in both estimators.
DOP853_TABLEAU: dict[str, tuple] = {
    "c": (0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274,
          0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077,
          0.6512820512820513, 0.6, 0.8571428571428571, 1.0),
    "a": (
        (),
        (0.05260015195876773,),
        (0.0197250569845379, 0.0591751709536137),
        (0.02958758547680685, 0.0, 0.08876275643042054),
        (0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792),
        (0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242),
        (0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125),
        (0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328,
         -0.015319437748624402, 0.008273789163814023),
        (0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726,
         27.59209969944671, 20.154067550477894, -43.48988418106996),
        (0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843,
         21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627),
        (-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295,
         -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523,
         -3.0467644718982196),
        (2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625,
         -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063,
         12.360567175794303, 0.6433927460157636),
    ),
    "b": (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
          -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034,
          0.04471061572777259),
    "e3": (-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
           -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034,
           0.02265179219836082),
    "e5": (0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502,
           1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571,
           -0.022355307863886294),
}

#: How the stepper obtains the sines and cosines: ``"call"`` leaves them inside
#: the generated right-hand side (library calls per stage, the plain compiled
#: form), ``"stage"`` calls ``sin``/``cos`` per stage outside it, ``"rotation"``
#: rotates once-per-step values by the stage increments.
TRIG_MODES = {"call": 0, "stage": 1, "rotation": 2}


#: Compiler options of the kernels: C_FLAGS, and every symbol internal but the
#: driver's, so that the generated right-hand side is inlined into the stepper.
KERNEL_FLAGS = (*C_FLAGS, "-fvisibility=hidden")


def _c_array(values) -> str:
    return ", ".join(repr(float(v)) for v in values) or "0.0"


def _stages_c() -> dict[str, str]:
    """The DOP853 stage sums as explicit C with the nonzero coefficients only.

    The terms are summed in the order of the tableau's columns, as a loop over
    them would; dropping the zero coefficients saves a quarter of the
    multiply-adds of the stage sums.
    """
    tb = DOP853_TABLEAU
    funcs, calls = [], []
    for s_ in range(1, 12):
        terms = "".join(f"    acc += {a!r} * L->K[{j}][i];\n"
                        for j, a in enumerate(tb["a"][s_]) if a != 0.0)
        funcs.append(
            f"static inline void lane_stage_{s_}(Lane *L) {{\n"
            "  double dy[NI], xs[NI], trig[2 * NA + 3];\n"
            f"  const double hh = L->hh, cs = {tb['c'][s_]!r} * hh;\n"
            "  for (int i = 0; i < NI; ++i) {\n"
            "    double acc = 0.0;\n"
            f"{terms}"
            "    dy[i] = hh * acc;\n"
            "    xs[i] = L->x[i] + dy[i];\n"
            "  }\n"
            f"  trig_stage(&L->tb, {s_}, L->t, cs, xs, dy, trig);\n"
            "  rhs(L->t + cs, xs, L->p, trig, L->K[" + str(s_) + "]);\n"
            "}\n")
        calls.append(f"    for (int l = 0; l < LANES; ++l) if (L[l].b >= 0) "
                     f"lane_stage_{s_}(&L[l]);")
    sums = []
    for name, key in (("acc", "b"), ("a5", "e5"), ("a3", "e3")):
        sums += [f"    {name} += {c!r} * L->K[{j}][i];" for j, c in enumerate(tb[key]) if c != 0.0]
    return {"LANE_STAGES": "\n".join(funcs), "LANE_STAGE_CALLS": "\n".join(calls),
            "FINISH_SUMS": "\n".join(sums)}


def _tableau_c() -> str:
    tb = DOP853_TABLEAU
    rows = []
    for row in tb["a"]:
        full = list(row) + [0.0] * (12 - len(row))
        rows.append("{" + _c_array(full) + "}")
    return (f"static const double C8[12] = {{{_c_array(tb['c'])}}};\n"

            f"static const double A8[12][12] = {{{', '.join(rows)}}};\n"
            f"static const double B8[12] = {{{_c_array(tb['b'])}}};\n"
            f"static const double E3[12] = {{{_c_array(tb['e3'])}}};\n"
            f"static const double E5[12] = {{{_c_array(tb['e5'])}}};\n")


_DRIVER = r"""
/* ---- sourceseek.numeric.integrators driver ---- */
#define SS_EXPORT __attribute__((visibility("default")))
#define NX @NX@
#define NP @NP@
#define NA @NA@
#define DITHER @DITHER@
#define NG @NG@
#define TRIG_MODE @TRIG_MODE@
#define NI NX
#define SZARG @SZARG@
#define SZRES @SZRES@
#define SZIW @SZIW@
#define SZW @SZW@
#define BLOW_UP @BLOW_UP@
#define NNODE 16
/* inline max/min (the library's fmax and fmin are calls; NaN is handled apart) */
static inline double MAXD(double a, double b) { return a > b ? a : b; }
static inline double MIND(double a, double b) { return a < b ? a : b; }
/* An angle has no magnitude: its error is measured against atol + rtol * pi. */
#define ANGLE_SCALE 3.14159265358979
/* rotations by at most this angle use the polynomials, larger ones sin and cos */
#define ROT_BOUND 2.0

#include <string.h>
#include <stdint.h>

/* steps of a few sizes only, when the dither's rotations are cached */
#ifndef QUANTIZE
#define QUANTIZE (TRIG_MODE == 2 && DITHER)
#endif

static const int ANG[NA + 1] = {@ANG@};
static const int IS_ANG[NX] = {@IS_ANG@};
static const int GKIND[NG + 1] = {@GKIND@};  /* 0: nonzero, 1: positive */
static const double TWO_PI = 6.283185307179586476925286766559;
static const double RK4_NODES[4] = {0.0, 0.5, 0.5, 1.0};

@TABLEAU@

static inline void rhs(double t, const double *x, const double *p, const double *trig,
                       double *dx) {
  const casadi_real *arg[SZARG + 4];
  casadi_real *res[SZRES + 1];
  casadi_int iw[SZIW + 1];
  casadi_real w[SZW + 1];
  arg[0] = &t; arg[1] = x; arg[2] = p; arg[3] = trig;
  res[0] = dx;
  @RHS@(arg, res, iw, w, 0);
}

#if DITHER
static double dither_w(const double *p) {
  const casadi_real *arg[SZARG + 4];
  casadi_real *res[SZRES + 1];
  casadi_int iw[SZIW + 1];
  casadi_real w[SZW + 1];
  double out = 0.0;
  arg[0] = p; res[0] = &out;
  ss_dither_frequency(arg, res, iw, w, 0);
  return out;
}
#endif

#if NG > 0
static void guards(const double *x, const double *p, double *g) {
  const casadi_real *arg[SZARG + 4];
  casadi_real *res[SZRES + 1];
  casadi_int iw[SZIW + 1];
  casadi_real w[SZW + 1];
  arg[0] = x; arg[1] = p; res[0] = g;
  ss_guards(arg, res, iw, w, 0);
}
#endif

/* sin d, cos d for |d| <= 2: Taylor polynomials to d^23 and d^24 (the first
   omitted terms are below 3e-18 and 2e-19), evaluated by Estrin's scheme so
   that the chain of dependent operations is short (they sit on the critical
   path of a stage). */
static inline void estrin_sincos(double d, double *s, double *c) {
  const double y = d * d, y2 = y * y, y4 = y2 * y2, y8 = y4 * y4;
  /* sin d / d = sum_k (-1)^k y^k / (2k+1)!, k = 0..11 */
  const double a0 = 1.0 - y * (1.0 / 6.0), a1 = 1.0 / 120.0 - y * (1.0 / 5040.0);
  const double a2 = 1.0 / 362880.0 - y * (1.0 / 39916800.0);
  const double a3 = 1.0 / 6227020800.0 - y * (1.0 / 1307674368000.0);
  const double a4 = 1.0 / 355687428096000.0 - y * (1.0 / 121645100408832000.0);
  const double a5 = 1.0 / 51090942171709440000.0 - y * (1.0 / 25852016738884976640000.0);
  const double sa = (a0 + a1 * y2) + (a2 + a3 * y2) * y4 + (a4 + a5 * y2) * y8;
  /* cos d = sum_k (-1)^k y^k / (2k)!, k = 0..12 */
  const double b0 = 1.0 - y * 0.5, b1 = 1.0 / 24.0 - y * (1.0 / 720.0);
  const double b2 = 1.0 / 40320.0 - y * (1.0 / 3628800.0);
  const double b3 = 1.0 / 479001600.0 - y * (1.0 / 87178291200.0);
  const double b4 = 1.0 / 20922789888000.0 - y * (1.0 / 6402373705728000.0);
  const double b5 = 1.0 / 2432902008176640000.0 - y * (1.0 / 1124000727777607680000.0);
  const double b6 = 1.0 / 620448401733239439360000.0;
  const double ca = (b0 + b1 * y2) + (b2 + b3 * y2) * y4 + ((b4 + b5 * y2) + b6 * y4) * y8;
  *s = d * sa;
  *c = ca;
}

#define NCACHE 8
typedef struct {
  double wd;                          /* dither frequency [rad/s] */
  double sa[NA + 1], ca[NA + 1];      /* sin, cos of the angles at the step's start */
  double s0, c0;                      /* sin, cos of the dither phase at the step's start */
  double sd[NNODE], cd[NNODE];        /* ... at the stage nodes of the current step */
  /* rotations by w c_i h for recent steps h (direct-mapped cache) */
  double key[NCACHE], rs[NCACHE][NNODE], rc[NCACHE][NNODE];
  int nn[NCACHE];
} Trig;

/* h rounded down to 4 significant bits (16 values per octave), so that the
   dither rotations of a step are reused by the many steps of the same size. */
static inline double quantize_step(double h) {
  uint64_t u;
  memcpy(&u, &h, sizeof u);
  u &= ~((((uint64_t)1) << 48) - 1);
  memcpy(&h, &u, sizeof h);
  return h;
}

static inline int cache_slot(double h) {
  uint64_t u;
  memcpy(&u, &h, sizeof u);
  return (int)((u >> 48) & (NCACHE - 1));
}

/* At the start of a step (state x at time t). */
static inline void trig_begin(Trig *tb, double t, const double *x) {
#if TRIG_MODE == 2
  for (int i = 0; i < NA; ++i) { tb->sa[i] = sin(x[ANG[i]]); tb->ca[i] = cos(x[ANG[i]]); }
#endif
#if TRIG_MODE == 2 && DITHER
  tb->s0 = sin(tb->wd * t); tb->c0 = cos(tb->wd * t);
#endif
  (void)tb; (void)t; (void)x;
}

/* Dither at the nodes t + c_i h of a step, by rotating the start's values. */
static inline void trig_nodes(Trig *tb, double t, double h, const double *nodes, int nn) {
#if TRIG_MODE == 2 && DITHER
  if (fabs(tb->wd * h) > ROT_BOUND) {
    for (int i = 0; i < nn; ++i) {
      double ph = tb->wd * (t + nodes[i] * h);
      tb->sd[i] = sin(ph); tb->cd[i] = cos(ph);
    }
    return;
  }
  int k = cache_slot(h);
  if (tb->key[k] != h || tb->nn[k] != nn) {
    for (int i = 0; i < nn; ++i) estrin_sincos(tb->wd * nodes[i] * h, &tb->rs[k][i], &tb->rc[k][i]);
    tb->key[k] = h;
    tb->nn[k] = nn;
  }
  for (int i = 0; i < nn; ++i) {
    tb->sd[i] = tb->s0 * tb->rc[k][i] + tb->c0 * tb->rs[k][i];
    tb->cd[i] = tb->c0 * tb->rc[k][i] - tb->s0 * tb->rs[k][i];
  }
#endif
  (void)tb; (void)t; (void)h; (void)nodes; (void)nn;
}

/* The trig inputs at stage node i: state xs = x + dy at time t + dt. */
static inline void trig_stage(const Trig *tb, int node, double t, double dt, const double *xs,
                              const double *dy, double *trig) {
#if TRIG_MODE == 1
  for (int i = 0; i < NA; ++i) { trig[2 * i] = sin(xs[ANG[i]]); trig[2 * i + 1] = cos(xs[ANG[i]]); }
#if DITHER
  trig[2 * NA] = sin(tb->wd * (t + dt)); trig[2 * NA + 1] = cos(tb->wd * (t + dt));
#endif
#elif TRIG_MODE == 2
  for (int i = 0; i < NA; ++i) {
    double d = dy[ANG[i]];
    if (fabs(d) <= ROT_BOUND) {
      double sd, cd;
      estrin_sincos(d, &sd, &cd);
      trig[2 * i] = tb->sa[i] * cd + tb->ca[i] * sd;
      trig[2 * i + 1] = tb->ca[i] * cd - tb->sa[i] * sd;
    } else {
      trig[2 * i] = sin(xs[ANG[i]]); trig[2 * i + 1] = cos(xs[ANG[i]]);
    }
  }
#if DITHER
  trig[2 * NA] = tb->sd[node]; trig[2 * NA + 1] = tb->cd[node];
#endif
#endif
  (void)tb; (void)node; (void)t; (void)dt; (void)xs; (void)dy; (void)trig;
}

/* Angles into [-pi, pi], whole turns counted apart. */
static inline void wrap(double *x, double *turns) {
  for (int i = 0; i < NA; ++i) {
    double v = x[ANG[i]];
    if (v > 3.14159265358979 || v < -3.14159265358979) {
      double k = nearbyint(v / TWO_PI);
      x[ANG[i]] = v - k * TWO_PI;
      turns[i] += k;
    }
  }
}

static inline void unwrap(const double *x, const double *turns, double *out) {
  for (int i = 0; i < NX; ++i) out[i] = x[i];
  for (int i = 0; i < NA; ++i) out[ANG[i]] = x[ANG[i]] + turns[i] * TWO_PI;
}

/* 0 when the new state is admissible, else a status code */
static inline int check_state(const double *xn) {
  for (int i = 0; i < NI; ++i) {
    if (!isfinite(xn[i])) return 2;
    if (i < NX && !IS_ANG[i] && fabs(xn[i]) > BLOW_UP) return 1;
  }
  return 0;
}

#if NG > 0
static inline int check_guards(const double *xu, const double *p, double *gprev, int first) {
  double g[NG];
  guards(xu, p, g);
  for (int i = 0; i < NG; ++i) {
    if (GKIND[i] == 1) { if (!(g[i] > 0.0)) return 5; }
    else if (g[i] == 0.0 || !isfinite(g[i]) || (!first && ((g[i] > 0) != (gprev[i] > 0))))
      return 5;
  }
  for (int i = 0; i < NG; ++i) gprev[i] = g[i];
  return 0;
}
#endif

static double initial_step(double t0, const double *x0, const double *f0, const double *p,
                           Trig *tb, double span, double rtol, double atol, long *nrhs) {
  double d0 = 0.0, d1 = 0.0, d2 = 0.0, h0, h1, x1[NI], dy[NI], f1[NI], trig[2 * NA + 3];
  double sc[NI], node = 1.0;
  for (int i = 0; i < NI; ++i) {
    sc[i] = atol + (IS_ANG[i] ? ANGLE_SCALE : fabs(x0[i])) * rtol;
    d0 += (x0[i] / sc[i]) * (x0[i] / sc[i]);
    d1 += (f0[i] / sc[i]) * (f0[i] / sc[i]);
  }
  d0 = sqrt(d0 / NI); d1 = sqrt(d1 / NI);
  h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  if (h0 > span) h0 = span;
  for (int i = 0; i < NI; ++i) { dy[i] = h0 * f0[i]; x1[i] = x0[i] + dy[i]; }
  trig_nodes(tb, t0, h0, &node, 1);
  trig_stage(tb, 0, t0, h0, x1, dy, trig);
  rhs(t0 + h0, x1, p, trig, f1);
  *nrhs += 1;
  for (int i = 0; i < NI; ++i) d2 += ((f1[i] - f0[i]) / sc[i]) * ((f1[i] - f0[i]) / sc[i]);
  d2 = sqrt(d2 / NI) / h0;
  if (d1 <= 1e-15 && d2 <= 1e-15) h1 = MAXD(1e-6, h0 * 1e-3);
  else h1 = pow(0.01 / MAXD(d1, d2), 1.0 / 8.0);
  h1 = MIND(100.0 * h0, h1);
  return MIND(h1, span);
}

/* Shared start of both schemes: internal state, turns, first checks. */
static int member_start(const double *x0, const double *p, double *x, double *turns, Trig *tb,
                        double *gprev) {
  int st;
  for (int i = 0; i < NX; ++i) x[i] = x0[i];
  for (int i = NX; i < NI; ++i) x[i] = 0.0;
  for (int i = 0; i <= NA; ++i) turns[i] = 0.0;
  tb->wd = 0.0;
  for (int i = 0; i < NCACHE; ++i) { tb->key[i] = -1.0; tb->nn[i] = 0; }
#if DITHER
  tb->wd = dither_w(p);
#endif
  wrap(x, turns);
  st = check_state(x);
#if NG > 0
  if (!st) st = check_guards(x0, p, gprev, 1);
#endif
  (void)gprev;
  return st;
}

/* One member, classical RK4 with nsub equal steps per sample interval. */
static int rk4_member(const double *x0, const double *p, long N, const double *tg, long nsub,
                      double *xo, double *tfail, double *xfail, long *stats) {
  double x[NI], xn[NI], xs[NI], dy[NI], k1[NI], k2[NI], k3[NI], k4[NI], trig[2 * NA + 3];
  double turns[NA + 1], xu[NX], gprev[NG + 1];
  Trig tb;
  long nsteps = 0, k = 0;
  int st = 0;
  double t = tg[0];
  (void)xu;
  for (int i = 0; i < NX; ++i) xo[i] = x0[i];
  st = member_start(x0, p, x, turns, &tb, gprev);
  if (st) goto fail;
  for (k = 1; k < N; ++k) {
    double h = (tg[k] - tg[k - 1]) / (double)nsub, h2 = 0.5 * h;
    for (long j = 0; j < nsub; ++j) {
      t = tg[k - 1] + (double)j * h;
      trig_begin(&tb, t, x);
      trig_nodes(&tb, t, h, RK4_NODES, 4);
      for (int i = 0; i < NI; ++i) dy[i] = 0.0;
      trig_stage(&tb, 0, t, 0.0, x, dy, trig);
      rhs(t, x, p, trig, k1);
      for (int i = 0; i < NI; ++i) { dy[i] = h2 * k1[i]; xs[i] = x[i] + dy[i]; }
      trig_stage(&tb, 1, t, h2, xs, dy, trig);
      rhs(t + h2, xs, p, trig, k2);
      for (int i = 0; i < NI; ++i) { dy[i] = h2 * k2[i]; xs[i] = x[i] + dy[i]; }
      trig_stage(&tb, 2, t, h2, xs, dy, trig);
      rhs(t + h2, xs, p, trig, k3);
      for (int i = 0; i < NI; ++i) { dy[i] = h * k3[i]; xs[i] = x[i] + dy[i]; }
      trig_stage(&tb, 3, t, h, xs, dy, trig);
      rhs(t + h, xs, p, trig, k4);
      for (int i = 0; i < NI; ++i)
        xn[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
      st = check_state(xn);
#if NG > 0
      if (!st) { unwrap(xn, turns, xu); st = check_guards(xu, p, gprev, 0); }
#endif
      if (st) goto fail;
      for (int i = 0; i < NI; ++i) x[i] = xn[i];
      wrap(x, turns);
      nsteps += 1;
    }
    t = tg[k];
    unwrap(x, turns, xo + k * NX);
  }
  stats[0] = nsteps; stats[1] = 4 * nsteps; stats[2] = 0; stats[3] = N - 1;
  return 0;
fail:
  *tfail = t;
  unwrap(x, turns, xfail);
  stats[0] = nsteps; stats[1] = 4 * nsteps; stats[2] = 0; stats[3] = k > 0 ? k - 1 : 0;
  return st;
}

/* ---- DOP853 on LANES members at once ----
   Each lane integrates its own member with its own steps; the stages of the
   lanes are computed one after the other, so that the out-of-order core
   overlaps the lanes' independent chains of dependent operations (one
   member alone is bound by their latency). A lane that finishes takes the
   next member. The arithmetic of a member does not depend on its lane or
   its neighbours. */
#ifndef LANES
#define LANES 2
#endif

typedef struct {
  long b;                               /* member, -1: idle */
  const double *p;
  double *xo;
  double x[NI], xn[NI], K[13][NI], turns[NA + 1], gprev[NG + 1];
  Trig tb;
  double t, h, hh, errold;
  long k, nst, nsteps, nrhs, nrej;
  int rejected, nan_seen, last;
} Lane;

typedef struct {
  const double *X0, *P, *tg, *h_init;
  long N, max_steps;
  double rtol, atol, beta, expo;
  double *XO, *tfail, *xfail;
  int *status;
  long *stats;
} Job;

static const double NODES13[13] = {0.0, 0.05260015195876773, 0.0789002279381516,
  0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077,
  0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0};

static void lane_end(Lane *L, const Job *J, int st) {
  long b = L->b;
  J->status[b] = st;
  if (st) {
    J->tfail[b] = L->t;
    unwrap(L->x, L->turns, J->xfail + b * NX);
  }
  J->stats[4 * b] = L->nsteps; J->stats[4 * b + 1] = L->nrhs;
  J->stats[4 * b + 2] = L->nrej; J->stats[4 * b + 3] = st ? L->k - 1 : J->N - 1;
  L->b = -1;
}

/* Load member b into the lane; 0 when it is ready to step. */
static int lane_load(Lane *L, const Job *J, long b) {
  double dy[NI], trig[2 * NA + 3];
  const double *x0 = J->X0 + b * NX;
  int st;
  L->b = b; L->p = J->P + b * NP; L->xo = J->XO + b * J->N * NX;
  L->t = J->tg[0]; L->errold = 1e-4; L->k = 1; L->nst = 0;
  L->nsteps = 0; L->nrhs = 0; L->nrej = 0; L->rejected = 0; L->nan_seen = 0;
  for (int i = 0; i < NX; ++i) L->xo[i] = x0[i];
  for (int i = 0; i < NI; ++i) dy[i] = 0.0;
  st = member_start(x0, L->p, L->x, L->turns, &L->tb, L->gprev);
  if (st) { lane_end(L, J, st); return -1; }
  trig_begin(&L->tb, L->t, L->x);
  trig_nodes(&L->tb, L->t, 0.0, NODES13, 1);
  trig_stage(&L->tb, 0, L->t, 0.0, L->x, dy, trig);
  rhs(L->t, L->x, L->p, trig, L->K[0]);
  L->nrhs = 1;
  if (J->N < 2) { lane_end(L, J, 0); return -1; }
  L->h = (J->h_init && J->h_init[b] > 0) ? J->h_init[b]
       : initial_step(L->t, L->x, L->K[0], L->p, &L->tb, J->tg[J->N - 1] - J->tg[0], J->rtol,
                      J->atol, &L->nrhs);
  return 0;
}

/* Before an attempt: the step hh; 0 when ready, else the member ended. */
static int lane_prepare(Lane *L, const Job *J) {
  double tend = J->tg[L->k];
  if (L->nst >= J->max_steps) { lane_end(L, J, 4); return -1; }
  if (L->h < 1e-9 * (1.0 + fabs(L->t)) && L->h < 10.0 * (nextafter(L->t, INFINITY) - L->t)) {
    lane_end(L, J, L->nan_seen ? 2 : 3);
    return -1;
  }
  L->hh = L->h; L->last = 0;
  if (L->t + 1.01 * L->hh >= tend) { L->hh = tend - L->t; L->last = 1; }
#if QUANTIZE
  else L->hh = quantize_step(L->hh);
#endif
  trig_nodes(&L->tb, L->t, L->hh, NODES13, 13);
  return 0;
}

@LANE_STAGES@
/* After the stages: error, accept or reject, samples. Returns 1 when the member ended. */
static int lane_finish(Lane *L, const Job *J) {
  double dy[NI], trig[2 * NA + 3], e5 = 0.0, e3 = 0.0, err, xu[NX];
  const double hh = L->hh;
  int st;
  (void)xu;
  L->nrhs += 11;
  for (int i = 0; i < NI; ++i) {
    double acc = 0.0, a5 = 0.0, a3 = 0.0, sc;
@FINISH_SUMS@
    dy[i] = hh * acc;
    L->xn[i] = L->x[i] + dy[i];
    sc = 1.0 / (J->atol + J->rtol * (IS_ANG[i] ? ANGLE_SCALE
                                              : MAXD(fabs(L->x[i]), fabs(L->xn[i]))));
    a5 *= sc; a3 *= sc;
    e5 += a5 * a5; e3 += a3 * a3;
  }
  if (e5 == 0.0 && e3 == 0.0) err = 0.0;
  else err = hh * e5 / sqrt((e5 + 0.01 * e3) * NI);
  if (err < 1.0) {
    double fac, tn = L->last ? J->tg[L->k] : L->t + hh;
    if (err == 0.0) fac = 10.0;
    else if (J->beta > 0.0)  /* Lund stabilization (Hairer's BETA) */
      fac = 0.9 * exp(J->beta * log(L->errold) - J->expo * log(err));
    else fac = 0.9 * pow(err, -J->expo);
    fac = MIND(10.0, fac);
    if (L->rejected) fac = MIND(1.0, fac);
    st = check_state(L->xn);
#if NG > 0
    if (!st) { unwrap(L->xn, L->turns, xu); st = check_guards(xu, L->p, L->gprev, 0); }
#endif
    if (st) { lane_end(L, J, st); return 1; }
    trig_stage(&L->tb, 12, L->t, hh, L->xn, dy, trig);
    rhs(tn, L->xn, L->p, trig, L->K[12]);
    L->nrhs += 1;
    L->t = tn;
    for (int i = 0; i < NI; ++i) { L->x[i] = L->xn[i]; L->K[0][i] = L->K[12][i]; }
    wrap(L->x, L->turns);
    trig_begin(&L->tb, L->t, L->x);
    L->nsteps += 1; L->nst += 1;
    if (L->last) {  /* a sample: keep the proposal made before shortening the step */
      unwrap(L->x, L->turns, L->xo + L->k * NX);
      L->k += 1;
      L->nst = 0;
      L->h = fac >= 1.0 ? MAXD(L->h, hh * fac) : hh * fac;
    } else {
      L->h = hh * fac;
      L->errold = MAXD(err, 1e-4);  /* a step shortened to a sample says little */
    }
    L->rejected = 0; L->nan_seen = 0;
    if (L->k >= J->N) { lane_end(L, J, 0); return 1; }
  } else {
    int bad = !isfinite(err);
    L->h = hh * (bad ? 0.2 : MAXD(0.2, 0.9 * pow(err, -J->expo)));
    L->rejected = 1; L->nrej += 1; L->nan_seen = bad;
  }
  return 0;
}

/* Members b0 <= b < b1 of a batch. X0: (B, NX), P: (B, NP), XO: (B, N, NX),
   status: (B,), tfail: (B,), xfail: (B, NX), stats: (B, 4). */
SS_EXPORT void ss_dop853(long b0, long b1, const double *X0, const double *P, long N,
                         const double *tg, double rtol, double atol, long max_steps,
                         const double *h_init, double beta, double *XO, int *status,
                         double *tfail, double *xfail, long *stats) {
  Lane L[LANES];
  Job J;
  long next = b0;
  int active = 0;
  J.X0 = X0; J.P = P; J.tg = tg; J.h_init = h_init; J.N = N; J.max_steps = max_steps;
  J.rtol = rtol; J.atol = atol; J.beta = beta; J.expo = 1.0 / 8.0 - 0.2 * beta;
  J.XO = XO; J.tfail = tfail; J.xfail = xfail; J.status = status; J.stats = stats;
  for (int l = 0; l < LANES; ++l) {
    L[l].b = -1;
    while (L[l].b < 0 && next < b1) lane_load(&L[l], &J, next++);
    active += L[l].b >= 0;
  }
  while (active) {
    for (int l = 0; l < LANES; ++l)
      while (L[l].b >= 0 && lane_prepare(&L[l], &J))
        while (L[l].b < 0 && next < b1) lane_load(&L[l], &J, next++);
@LANE_STAGE_CALLS@
    active = 0;
    for (int l = 0; l < LANES; ++l) {
      if (L[l].b >= 0 && lane_finish(&L[l], &J))
        while (L[l].b < 0 && next < b1) lane_load(&L[l], &J, next++);
      active += L[l].b >= 0;
    }
  }
}

SS_EXPORT void ss_rk4(long b0, long b1, const double *X0, const double *P, long N,
                      const double *tg, long nsub, double *XO, int *status, double *tfail,
                      double *xfail, long *stats) {
  for (long b = b0; b < b1; ++b)
    status[b] = rk4_member(X0 + b * NX, P + b * NP, N, tg, nsub, XO + b * N * NX, tfail + b,
                           xfail + b * NX, stats + 4 * b);
}
"""


@dataclass(frozen=True)
class KernelSpec:
    """Everything needed to build a stepper kernel: plain data, picklable.

    A Dask worker receives this (not CasADi objects) and compiles it, or
    loads it from its own disk cache.

    Attributes
    ----------
    source : str
        Complete C source (generated right-hand side and driver).
    name : str
        Stem of the shared library's name.
    n_states, n_params : int
        Sizes of x and p.
    angle_states : tuple of int
        Wrapped states.
    trig_mode : str
        One of :data:`TRIG_MODES`.
    """

    source: str
    name: str
    n_states: int
    n_params: int
    angle_states: tuple[int, ...]
    trig_mode: str

    @property
    def digest(self) -> str:
        """SHA-256 of the source (identifies the kernel)."""
        return hashlib.sha256(self.source.encode()).hexdigest()


@dataclass(frozen=True)
class KernelResult:
    """What a kernel call returns, for B members and N samples.

    Attributes
    ----------
    x : numpy.ndarray
        Samples, shape (B, N, n); rows after a member's failure are NaN.
    status : numpy.ndarray
        Status code per member, shape (B,) (see :data:`STATUS`).
    t_fail : numpy.ndarray
        Last valid time [s] of a failed member, shape (B,) (NaN if none).
    x_fail : numpy.ndarray
        State at that time, shape (B, n).
    n_steps, n_rhs, n_rejected : numpy.ndarray
        Accepted steps, right-hand-side evaluations, rejected steps, shape (B,).
    wall_time_s : float
        Wall time of the call [s].
    """

    x: np.ndarray
    status: np.ndarray
    t_fail: np.ndarray
    x_fail: np.ndarray
    n_steps: np.ndarray
    n_rhs: np.ndarray
    n_rejected: np.ndarray
    wall_time_s: float

    @property
    def ok(self) -> np.ndarray:
        """Which members succeeded, shape (B,) bool."""
        return self.status == 0


def default_threads() -> int:
    """Threads for a batch: ``$SOURCESEEK_THREADS`` or the number of usable cores."""
    env = os.environ.get("SOURCESEEK_THREADS")
    if env and env.strip().isdigit() and int(env) > 0:
        return int(env)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


_dp = ctypes.POINTER(ctypes.c_double)
_ip = ctypes.POINTER(ctypes.c_int)
_lp = ctypes.POINTER(ctypes.c_long)


def _ptr(a: np.ndarray, kind=_dp):
    return a.ctypes.data_as(kind)


class StepperKernel:
    """A loaded stepper kernel (DOP853 and RK4 on one right-hand side).

    Parameters
    ----------
    spec : KernelSpec
        What to build.

    Attributes
    ----------
    spec : KernelSpec
    built : bool
        Whether this process compiled it (False: loaded from the disk cache).
    path : pathlib.Path
        The shared library.
    """

    def __init__(self, spec: KernelSpec):
        self.spec = spec
        self.path, self.built = build_shared_library(spec.source, spec.name, flags=KERNEL_FLAGS)
        lib = ctypes.CDLL(str(self.path))
        self._dop = lib.ss_dop853
        self._dop.restype = None
        self._dop.argtypes = [ctypes.c_long, ctypes.c_long, _dp, _dp, ctypes.c_long, _dp,
                              ctypes.c_double, ctypes.c_double, ctypes.c_long, _dp,
                              ctypes.c_double, _dp, _ip, _dp, _dp, _lp]
        self._rk4 = lib.ss_rk4
        self._rk4.restype = None
        self._rk4.argtypes = [ctypes.c_long, ctypes.c_long, _dp, _dp, ctypes.c_long, _dp,
                              ctypes.c_long, _dp, _ip, _dp, _dp, _lp]
        self._lib = lib

    def run(self, x0: np.ndarray, p: np.ndarray, tgrid: np.ndarray, *, scheme: str = "dop853",
            rtol: float = 1e-8, atol: float = 1e-10, max_steps: int = 200_000,
            nsub: int = 1, h_init: np.ndarray | None = None, beta: float | None = None,
            threads: int | None = None) -> KernelResult:
        """Integrate B members on the sample grid `tgrid`.

        Parameters
        ----------
        x0 : numpy.ndarray
            Initial states, shape (B, n).
        p : numpy.ndarray
            Parameter vectors, shape (B, m).
        tgrid : numpy.ndarray
            Sample times [s], shape (N,), increasing; ``tgrid[0]`` is the
            initial time.
        scheme : {"dop853", "rk4"}
            Adaptive DOP853 or fixed-step RK4.
        rtol, atol : float
            Tolerances (DOP853).
        max_steps : int
            Maximum accepted steps between two samples (DOP853).
        nsub : int
            Steps per sample interval (RK4).
        h_init : numpy.ndarray, optional
            First step [s] per member, shape (B,); default SciPy's choice.
        beta : float, optional
            Lund stabilization of the step control (Hairer's ``BETA``): the
            new step is ``h 0.9 err^-(1/8 - beta/5) err_old^beta``; 0 gives
            SciPy's control. Default :data:`DOP853_BETA`.
        threads : int, optional
            Threads (default :func:`default_threads`); members are split in
            chunks, each chunk one call without the GIL.

        Returns
        -------
        KernelResult
        """
        import time

        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        p = np.ascontiguousarray(p, dtype=np.float64)
        tg = np.ascontiguousarray(tgrid, dtype=np.float64)
        B, n = x0.shape
        if n != self.spec.n_states or p.shape != (B, self.spec.n_params):
            raise ValueError(f"shapes x0 {x0.shape}, p {p.shape} do not fit the kernel "
                             f"(n = {self.spec.n_states}, m = {self.spec.n_params})")
        N = tg.shape[0]
        xo = np.full((B, N, n), np.nan)
        status = np.zeros(B, dtype=np.intc)
        tfail = np.full(B, np.nan)
        xfail = np.full((B, n), np.nan)
        stats = np.zeros((B, 4), dtype=np.int_)
        hi = None if h_init is None else np.ascontiguousarray(h_init, dtype=np.float64)
        beta = DOP853_BETA if beta is None else float(beta)
        if scheme == "dop853":
            def call(b0: int, b1: int) -> None:
                self._dop(b0, b1, _ptr(x0), _ptr(p), N, _ptr(tg), float(rtol), float(atol),
                          int(max_steps), None if hi is None else _ptr(hi), float(beta),
                          _ptr(xo),
                          _ptr(status, _ip), _ptr(tfail), _ptr(xfail), _ptr(stats, _lp))
        elif scheme == "rk4":
            def call(b0: int, b1: int) -> None:
                self._rk4(b0, b1, _ptr(x0), _ptr(p), N, _ptr(tg), int(nsub), _ptr(xo),
                          _ptr(status, _ip), _ptr(tfail), _ptr(xfail), _ptr(stats, _lp))
        else:
            raise ValueError(f"unknown scheme {scheme!r} (dop853, rk4)")
        nthreads = min(threads or default_threads(), B)
        start = time.perf_counter()
        if nthreads <= 1:
            call(0, B)
        else:
            # members differ in cost: several chunks per thread balance the load
            edges = np.linspace(0, B, min(B, 4 * nthreads) + 1).astype(int)
            with ThreadPoolExecutor(max_workers=nthreads) as pool:
                list(pool.map(lambda i: call(int(edges[i]), int(edges[i + 1])),
                              range(len(edges) - 1)))
        wall = time.perf_counter() - start
        # samples after a failure are not part of the solution
        for b in np.flatnonzero(status != 0):
            xo[b, int(stats[b, 3]) + 1:] = np.nan
        return KernelResult(x=xo, status=status.astype(int), t_fail=tfail, x_fail=xfail,
                            n_steps=stats[:, 0].copy(), n_rhs=stats[:, 1].copy(),
                            n_rejected=stats[:, 2].copy(), wall_time_s=wall)


def kernel_spec(compiled, *, trig_mode: str = "rotation") -> KernelSpec:
    """The C source of the stepper kernel of a compiled closed loop.

    Parameters
    ----------
    compiled : CompiledLoop
        From :func:`sourceseek.codegen.generate.compile_closed_loop`.
    trig_mode : {"rotation", "stage", "call"}
        How sines and cosines are obtained (see :data:`TRIG_MODES`);
        ``"call"`` keeps them inside the generated right-hand side (the plain
        compiled form, used as the baseline of the benchmark).

    Returns
    -------
    KernelSpec
    """
    if trig_mode not in TRIG_MODES:
        raise ValueError(f"trig_mode must be one of {', '.join(TRIG_MODES)}")
    n = int(compiled.x.numel())
    m = int(compiled.p.numel())
    use_trig = trig_mode != "call" and compiled.f_trig is not None
    angles = tuple(compiled.angle_states) if use_trig else ()
    dither = use_trig and compiled.dither_frequency is not None
    if use_trig:
        f = compiled.f_trig
        trig = ca.SX.sym("trig", f.size1_in(3))
        fr = ca.Function("ss_rhs", [compiled.t, compiled.x, compiled.p, trig],
                         f.call([compiled.t, compiled.x, compiled.p, trig]))
    else:
        fr = ca.Function("ss_rhs", [compiled.t, compiled.x, compiled.p],
                         [compiled.ode])
    funcs = [fr]
    if dither:
        funcs.append(ca.Function("ss_dither_frequency", [compiled.p],
                                 compiled.dither_frequency.call([compiled.p])))
    ng = 0
    if compiled.guards is not None:
        g = compiled.guards
        funcs.append(ca.Function("ss_guards", [compiled.x, compiled.p],
                                 g.call([compiled.x, compiled.p])))
        ng = int(g.size1_out(0))
    mode = TRIG_MODES[trig_mode] if use_trig else 0
    sizes = {k: max(getattr(f, k)() for f in funcs) for k in ("sz_arg", "sz_res", "sz_iw",
                                                             "sz_w")}
    driver = _DRIVER
    kinds = [1 if k == "positive" else 0 for k in compiled.guard_kinds]
    subs = {
        "NX": n, "NP": m, "NA": len(angles), "DITHER": int(dither), "NG": ng,
        "TRIG_MODE": mode, "SZARG": sizes["sz_arg"], "SZRES": sizes["sz_res"],
        "SZIW": sizes["sz_iw"], "SZW": sizes["sz_w"], "BLOW_UP": repr(BLOW_UP_BOUND),
        "ANG": ", ".join(str(a) for a in angles) or "0",
        "IS_ANG": ", ".join("1" if i in angles else "0" for i in range(n)),
        "GKIND": ", ".join(str(k) for k in kinds) or "0",
        "TABLEAU": _tableau_c(), "RHS": "ss_rhs", **_stages_c(),
    }
    for key, val in subs.items():
        driver = driver.replace(f"@{key}@", str(val))
    # every generated symbol is internal (so it is inlined); only the driver is exported
    source = ("#define _GNU_SOURCE\n#define CASADI_SYMBOL_EXPORT\n" + c_source(funcs)
              + driver)
    tag = f"ss_{compiled.name}_{trig_mode}"
    return KernelSpec(source=source, name=tag, n_states=n, n_params=m, angle_states=angles,
                      trig_mode=trig_mode if use_trig else "call")


_KERNELS: dict[str, StepperKernel] = {}


def load_kernel(spec: KernelSpec) -> StepperKernel:
    """The kernel of `spec`, compiled once per machine and loaded once per process.

    Parameters
    ----------
    spec : KernelSpec
        From :func:`kernel_spec`.

    Returns
    -------
    StepperKernel

    Raises
    ------
    RuntimeError
        Without a C compiler (see :func:`sourceseek.codegen.generate.find_c_compiler`).
    """
    key = spec.digest
    if key not in _KERNELS:
        _KERNELS[key] = StepperKernel(spec)
    return _KERNELS[key]


_SPECS: dict[tuple, tuple[object, KernelSpec]] = {}


def kernel_for(compiled, *, trig_mode: str = "rotation") -> StepperKernel | None:
    """The stepper kernel of `compiled`, or None when there is no C compiler.

    Parameters
    ----------
    compiled : CompiledLoop
        From :func:`sourceseek.codegen.generate.compile_closed_loop`.
    trig_mode : {"rotation", "stage", "call"}
        See :func:`kernel_spec`.

    Returns
    -------
    StepperKernel or None
    """
    if find_c_compiler() is None:
        return None
    key = (id(compiled), trig_mode)
    if key not in _SPECS:  # the entry holds `compiled`, so its id is not reused
        _SPECS[key] = (compiled, kernel_spec(compiled, trig_mode=trig_mode))
    return load_kernel(_SPECS[key][1])


# --------------------------------------------------------------------------
# Fixed-step RK4 in CasADi: mapaccum over steps and samples, map over a batch
# --------------------------------------------------------------------------

def rk4_casadi(compiled, nsub: int, chunk: int) -> ca.Function:
    """RK4 over `chunk` sample intervals with `nsub` steps each, as one CasADi function.

    The step is an SX function; ``mapaccum`` repeats it `nsub` times per sample
    interval and the interval `chunk` times. Angles are wrapped into
    [-pi, pi) after every step (the turns are accumulated apart); the dither's
    ``sin(w t), cos(w t)`` are carried by the rotation recurrence
    ``(s, c) <- (s cos(w h/2) + c sin(w h/2), c cos(w h/2) - s sin(w h/2))``
    through the stages and steps of an interval and recomputed exactly at
    the start of each interval.

    Parameters
    ----------
    compiled : CompiledLoop
        From :func:`sourceseek.codegen.generate.compile_closed_loop`.
    nsub : int
        Steps per sample interval.
    chunk : int
        Sample intervals per call.

    Returns
    -------
    casadi.Function
        ``F(xw, turns, t0, dt, p) -> (xw_next, turns_next, X)``: `xw` the
        state with wrapped angles (n,), `turns` the whole turns of each angle
        (len(angle_states),), `t0` the start time, `dt` the sample interval,
        `p` the parameters (m,); `X` the unwrapped samples at
        ``t0 + dt, ..., t0 + chunk dt``, shape (n, chunk).
    """
    n = int(compiled.x.numel())
    use_trig = compiled.f_trig is not None
    angles = tuple(compiled.angle_states) if use_trig else ()
    dither = use_trig and compiled.dither_frequency is not None
    na = len(angles)
    two_pi = 2.0 * math.pi
    x = ca.SX.sym("x", n)
    p = compiled.p
    t = ca.SX.sym("t")
    h = ca.SX.sym("h")
    sc = ca.SX.sym("sc", 2 if dither else 0)
    rot = ca.SX.sym("rot", 2 if dither else 0)

    def f(tt, xx, s_d=None, c_d=None):
        if not use_trig:
            return compiled.f.call([tt, xx, p])[0]
        trig = []
        for a in angles:
            trig += [ca.sin(xx[a]), ca.cos(xx[a])]
        if dither:
            trig += [s_d, c_d]
        return compiled.f_trig.call([tt, xx, p, ca.vertcat(*trig)])[0]

    s0 = c0 = s1 = c1 = s2 = c2 = None
    if dither:
        s0, c0 = sc[0], sc[1]
        # rotation recurrence: (sin, cos) at t + h/2 and t + h
        s1, c1 = s0 * rot[0] + c0 * rot[1], c0 * rot[0] - s0 * rot[1]
        s2, c2 = s1 * rot[0] + c1 * rot[1], c1 * rot[0] - s1 * rot[1]
    k1 = f(t, x, s0, c0)
    k2 = f(t + h / 2, x + h / 2 * k1, s1, c1)
    k3 = f(t + h / 2, x + h / 2 * k2, s1, c1)
    k4 = f(t + h, x + h * k3, s2, c2)
    xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    turns = ca.SX.sym("turns", na)
    tn = []
    parts = [xn[i] for i in range(n)]
    for j, a in enumerate(angles):
        kk = ca.floor((xn[a] + math.pi) / two_pi)
        parts[a] = xn[a] - two_pi * kk
        tn.append(turns[j] + kk)
    acc_in = ca.vertcat(x, turns, sc, t)
    rot_out = [s2, c2] if s2 is not None and c2 is not None else []
    acc_out = ca.vertcat(*parts, *tn, *rot_out, t + h)
    step = ca.Function("rk4_step", [acc_in, p, h, rot], [acc_out])
    inner = step.mapaccum("rk4_interval", nsub)
    # one sample interval, re-anchoring the dither phase at its start
    xw = ca.MX.sym("xw", n)
    tw = ca.MX.sym("turns", na)
    t0 = ca.MX.sym("t0")
    hm = ca.MX.sym("h")
    pm = ca.MX.sym("p", p.numel())
    rotm = ca.MX.sym("rot", 2 if dither else 0)
    if dither:
        w = compiled.dither_frequency.call([pm])[0]
        scm = ca.vertcat(ca.sin(w * t0), ca.cos(w * t0))
    else:
        scm = ca.MX(0, 1)
    a0 = ca.vertcat(xw, tw, scm, t0)
    a1 = inner(a0, ca.repmat(pm, 1, nsub), ca.repmat(hm, 1, nsub), ca.repmat(rotm, 1, nsub))
    a1 = a1[:, -1]
    xw1, tw1 = a1[:n], a1[n:n + na]
    y = ca.vertcat(*[xw1[i] + (two_pi * tw1[angles.index(i)] if i in angles else 0)
                     for i in range(n)])
    interval = ca.Function("rk4_sample", [ca.vertcat(xw, tw), t0, pm, hm, rotm],
                           [ca.vertcat(xw1, tw1), y])
    outer = interval.mapaccum("rk4_chunk", chunk)
    # the exported function
    xw_in = ca.MX.sym("xw", n)
    tw_in = ca.MX.sym("turns", na)
    ts = ca.MX.sym("t0")
    dt = ca.MX.sym("dt")
    hh = dt / nsub
    if dither:
        w = compiled.dither_frequency.call([pm])[0]
        rv = ca.vertcat(ca.cos(w * hh / 2), ca.sin(w * hh / 2))
    else:
        rv = ca.MX(0, 1)
    tks = ts + dt * ca.DM(np.arange(chunk)).T
    acc, Y = outer(ca.vertcat(xw_in, tw_in), tks, ca.repmat(pm, 1, chunk),
                   ca.repmat(hh, 1, chunk), ca.repmat(rv, 1, chunk))
    acc = acc[:, -1]
    return ca.Function(f"ss_rk4_{compiled.name}_{nsub}_{chunk}", [xw_in, tw_in, ts, dt, pm],
                       [acc[:n], acc[n:n + na], Y], ["xw", "turns", "t0", "dt", "p"],
                       ["xw_next", "turns_next", "X"])
