"""The integrator core: a compiled Dormand-Prince 8(5,3) stepper and the classical RK4.

Every integration in the toolkit runs on one of the two schemes defined here,
each implemented once.

DOP853, adaptive (:class:`StepperKernel`)
    C in ``stepper.c`` next to this module. The right-hand side is the CasADi
    SX form that :mod:`sourceseek.codegen.generate` generates from the
    symbolic model. It is emitted as C (:func:`sourceseek.numeric.cbuild.c_source`),
    joined to a configuration prelude written from the Python tables here
    (sizes, angle states, guards, :data:`STATUS`, :data:`DOP853_TABLEAU`) and
    to ``stepper.c``, compiled once with the system C compiler, with warnings
    on (:data:`KERNEL_FLAGS`), and loaded with :mod:`ctypes`. The library is
    cached on disk, keyed by its whole source (``stepper.c`` included) and
    the compiler options, so a second run compiles nothing. A call releases
    the GIL, so a batch runs on several cores with threads. The sweeps run
    on it, locally and on a Dask cluster (the source travels as plain data,
    :class:`KernelSpec`).
RK4, fixed step (:func:`rk4_step`)
    One step, written once for any arithmetic: NumPy arrays (the lab's
    sampled-data loops step a batch of robots with the inputs held,
    :mod:`sourceseek.studies.lab`), CasADi symbols composed into a generated
    map (the drive loop's continuous part between two wheel-loop samples,
    :mod:`sourceseek.studies.drive_loop`), and whole sample intervals as one
    CasADi function (:func:`rk4_function`: the methods ``rk4`` and
    ``rk4-fixed`` of :mod:`sourceseek.numeric.simulate`, compiled by
    :func:`sourceseek.numeric.cbuild.compiled_function`, or interpreted when
    there is no C compiler).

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
    The classical RK4, ``nsub`` equal steps per sample interval.

Fewer operations where the maths allows (each measured in ``benchmarks/``):

* **Angles kept bounded.** A state that enters f only through its sine and
  cosine (the heading theta) is wrapped into [-pi, pi] after every step and
  the whole turns are counted apart (both schemes); the output adds them
  back, so theta is returned unwrapped. DOP853 measures its error against
  ``atol + rtol pi``: unwrapped, theta ~ omega0 t makes ``rtol |theta|`` grow
  without bound and the control of the heading (and so of the position)
  meaningless over long horizons.
* **Sines and cosines by rotation** (DOP853). ``sin``/``cos`` of the angles
  and of the dither phase ``w t`` are computed once per step; at each stage
  they are rotated by the stage increment d (``sin(b + d) = sin b cos d +
  cos b sin d``) with Taylor polynomials for ``sin d, cos d`` (|d| <= 2,
  truncation below 3e-18, evaluated by Estrin's scheme: a short chain of
  dependent operations), falling back to the library call for larger d. The
  dither's rotations depend on the step size only and are cached.
* **Lanes** (DOP853). A batch is integrated two members at a time per
  thread, stage by stage, so that the processor overlaps two independent
  chains of dependent operations; a member's arithmetic does not depend on
  its lane.

Failures stop a DOP853 member with a status (:data:`STATUS`: blow-up, NaN,
step-size collapse, too much work, crossing a domain guard of the field), the
last valid time and state; the other members of a batch go on. On request
(``stop_radius``, ``stop_center`` of :meth:`StepperKernel.run`) a member is
also stopped, with the status ``escaped``, at the first point of its solution
(the start or an accepted step) whose position (states 0 and 1, z1 and z2)
lies farther than the radius from the centre; the test only reads the state,
so a member's steps up to the stop, and a batch run without the option, are
unchanged.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
.. [2] E. Hairer, S. P. Norsett, G. Wanner, "Solving Ordinary Differential
   Equations I", 2nd ed., Springer, 1993, Sec. II.1 (RK4), II.5 and II.10 (DOP853).
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from sourceseek.core.errors import ParameterError
from sourceseek.numeric.cbuild import (
    C_FLAGS,
    WARNING_FLAGS,
    build_shared_library,
    c_source,
    find_c_compiler,
)

__all__ = [
    "BLOW_UP_BOUND",
    "DOP853_BETA",
    "DOP853_TABLEAU",
    "KERNEL_FLAGS",
    "STATUS",
    "STEPPER_C",
    "TRIG_MODES",
    "KernelResult",
    "KernelSpec",
    "StepperKernel",
    "default_threads",
    "kernel_for",
    "kernel_spec",
    "load_kernel",
    "rk4_function",
    "rk4_step",
    "check_stop_disk",
    "status_code",
]

#: The integrators' status codes and the cause each stands for: the one table (the C
#: kernel's ``SS_STATUS_*`` constants are written from it). 1-5 are failures; 6,
#: ``escaped``, is the stop requested by a stop radius (:meth:`StepperKernel.run`): the
#: position left the stop disk.
STATUS = {0: "ok", 1: "blow-up", 2: "nan", 3: "step-size-collapse", 4: "too-much-work",
          5: "singularity", 6: "escaped"}


def status_code(cause: str) -> int:
    """The code of cause `cause` in :data:`STATUS` (``"blow-up"`` -> 1, ``"escaped"`` -> 6)."""
    for code, name in STATUS.items():
        if name == cause:
            return code
    raise KeyError(f"no status code for {cause!r} ({', '.join(STATUS.values())})")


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


#: The C of the DOP853 kernel, read whenever a kernel's source is assembled
#: (so the library's cache key includes it).
STEPPER_C = Path(__file__).with_name("stepper.c")

#: Compiler options of the kernels: C_FLAGS, warnings on (``stepper.c`` has
#: none), and every symbol internal but ``ss_dop853``, so that the generated
#: right-hand side is inlined into the stepper.
KERNEL_FLAGS = (*C_FLAGS, *WARNING_FLAGS, "-fvisibility=hidden")

# CasADi's C keeps the parameters of its calling convention that a function
# does not use and defines its functions without prototypes: those two
# warnings are silenced for the generated part only.
_GENERATED_C = ('#pragma GCC diagnostic push\n'
                '#pragma GCC diagnostic ignored "-Wunused-parameter"\n'
                '#pragma GCC diagnostic ignored "-Wmissing-prototypes"\n'
                '{source}'
                '#pragma GCC diagnostic pop\n')


def _c_list(values) -> str:
    return "{" + (", ".join(str(v) for v in values) or "0") + "}"


def _sum_c(coefs) -> str:
    """``acc += c_j K[j][i]`` over the nonzero c_j, in column order, as C statements.

    Dropping the zero coefficients saves a quarter of the multiply-adds of
    the stage sums.
    """
    terms = [f"(acc) += {c!r} * (K)[{j}][i]" for j, c in enumerate(coefs) if c != 0.0]
    return "\\\n  " + "; \\\n  ".join(terms)


def _status_c() -> str:
    """The C constants ``SS_STATUS_<CAUSE>`` of :data:`STATUS`, one ``#define`` a line."""
    return "".join(f"#define SS_STATUS_{name.upper().replace('-', '_')} {code}\n"
                   for code, name in STATUS.items())


def _tableau_c() -> str:
    """The DOP853 tableau as the macros ``stepper.c`` expects."""
    tb = DOP853_TABLEAU
    out = ["#define DOP853_NODES " + _c_list(repr(float(c)) for c in (*tb["c"], 1.0))]
    for s_ in range(1, 12):
        out.append(f"#define DOP853_C_{s_} {tb['c'][s_]!r}")
        out.append(f"#define DOP853_A_{s_}(acc, K, i) {_sum_c(tb['a'][s_])}")
    for name, key in (("B", "b"), ("E5", "e5"), ("E3", "e3")):
        out.append(f"#define DOP853_{name}(acc, K, i) {_sum_c(tb[key])}")
    return "\n".join(out) + "\n"


def _prelude(n: int, m: int, angles: tuple[int, ...], dither: bool, kinds: list[int],
             mode: int, sizes: dict[str, int]) -> str:
    """The configuration of ``stepper.c`` for one closed loop (see the file's header)."""
    ng = len(kinds)
    lines = [
        "/* ---- configuration of stepper.c, written by sourceseek.numeric.integrators ---- */",
        f"#define NX {n}", f"#define NP {m}", f"#define NA {len(angles)}",
        f"#define DITHER {int(dither)}", f"#define NG {ng}", f"#define TRIG_MODE {mode}",
        f"#define SZARG {sizes['sz_arg']}", f"#define SZRES {sizes['sz_res']}",
        f"#define SZIW {sizes['sz_iw']}", f"#define SZW {sizes['sz_w']}",
        f"#define BLOW_UP {BLOW_UP_BOUND!r}",
        _status_c().rstrip("\n"),
        f"static const int ANG[NA + 1] = {_c_list(angles)};",
        f"static const int IS_ANG[NX] = {_c_list(int(i in angles) for i in range(n))};",
    ]
    if ng:
        lines.append(f"static const int GKIND[NG] = {_c_list(kinds)};  /* 1: positive */")
    return "\n".join(lines) + "\n" + _tableau_c()


@dataclass(frozen=True)
class KernelSpec:
    """Everything needed to build a stepper kernel: plain data, picklable.

    A Dask worker receives this (not CasADi objects) and compiles it, or
    loads it from its own disk cache.

    Attributes
    ----------
    source : str
        Complete C source: CasADi's C for the loop, the prelude, ``stepper.c``.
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
        Time [s] where a member stopped, shape (B,) (NaN for status ok): the last
        valid time of a failed member, the time of the first point beyond the
        stop radius of an ``escaped`` one.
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
    """A loaded stepper kernel: DOP853 on one right-hand side.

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
                              ctypes.c_double, _dp, _dp, _ip, _dp, _dp, _lp]
        self._lib = lib

    def run(self, x0: np.ndarray, p: np.ndarray, tgrid: np.ndarray, *, rtol: float = 1e-8,
            atol: float = 1e-10, max_steps: int = 200_000, h_init: np.ndarray | None = None,
            beta: float | None = None, threads: int | None = None,
            stop_radius: float | None = None,
            stop_center: tuple[float, float] | np.ndarray | None = None) -> KernelResult:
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
        rtol, atol : float
            Tolerances.
        max_steps : int
            Maximum accepted steps between two samples.
        h_init : numpy.ndarray, optional
            First step [s] per member, shape (B,); default SciPy's choice.
        beta : float, optional
            Lund stabilization of the step control (Hairer's ``BETA``): the
            new step is ``h 0.9 err^-(1/8 - beta/5) err_old^beta``; 0 gives
            SciPy's control. Default :data:`DOP853_BETA`.
        threads : int, optional
            Threads (default :func:`default_threads`); members are split in
            chunks, each chunk one call without the GIL.
        stop_radius : float, optional
            Stop radius R [m], > 0: a member whose position (states 0 and 1,
            z1 and z2) is farther than R from `stop_center` at its start or at
            an accepted step is stopped there with the status ``escaped``
            (:data:`STATUS`), its time and state in ``t_fail``, ``x_fail``
            and its samples after that time NaN, like a failed member's.
            Default None: no stop (the members' results are unchanged).
        stop_center : (float, float), optional
            The centre (z1, z2) [m] of the stop disk; required with
            `stop_radius`.

        Returns
        -------
        KernelResult

        Raises
        ------
        ValueError
            On shapes that do not fit the kernel, or a stop radius that is
            not a positive number, a centre that is not two finite numbers,
            or a kernel whose state 0 or 1 is an angle.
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
        stop = self._stop_disk(stop_radius, stop_center)

        def call(b0: int, b1: int) -> None:
            self._dop(b0, b1, _ptr(x0), _ptr(p), N, _ptr(tg), float(rtol), float(atol),
                      int(max_steps), None if hi is None else _ptr(hi), float(beta),
                      None if stop is None else _ptr(stop), _ptr(xo), _ptr(status, _ip),
                      _ptr(tfail), _ptr(xfail), _ptr(stats, _lp))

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
        # samples after a stop (a failure or an escape) are not part of the solution
        for b in np.flatnonzero(status != 0):
            xo[b, int(stats[b, 3]) + 1:] = np.nan
        return KernelResult(x=xo, status=status.astype(int), t_fail=tfail, x_fail=xfail,
                            n_steps=stats[:, 0].copy(), n_rhs=stats[:, 1].copy(),
                            n_rejected=stats[:, 2].copy(), wall_time_s=wall)


    def _stop_disk(self, radius: float | None,
                   center: tuple[float, float] | np.ndarray | None) -> np.ndarray | None:
        """``{c1, c2, R}`` of the stop disk as the kernel takes it, or None (no stop)."""
        stop = check_stop_disk(radius, center)
        if stop is None:
            return None
        if {0, 1} & set(self.spec.angle_states):
            raise ValueError("a stop radius needs the position in states 0 and 1, but one of "
                             "them is an angle in this kernel")
        r, (c1, c2) = stop
        return np.ascontiguousarray([c1, c2, r], dtype=np.float64)


#: A stop disk: the radius R [m] and the centre (z1, z2) [m].
StopDisk = tuple[float, tuple[float, float]]


def check_stop_disk(radius: float | None,
                    center: Sequence[float] | np.ndarray | None) -> StopDisk | None:
    """A stop disk ``(R, (c1, c2))`` checked, or None when `radius` is None.

    The one check of the option ``stop_radius``/``stop_center`` of
    :meth:`StepperKernel.run`, :func:`sourceseek.numeric.simulate.integrate_batch`
    and :func:`sourceseek.numeric.sweep.sweep`.

    Raises
    ------
    sourceseek.core.errors.ParameterError
        A centre without a radius, a radius that is not a positive number, or a centre
        that is not two finite numbers.
    """
    if radius is None:
        if center is not None:
            raise ParameterError("stop_center is given without stop_radius")
        return None
    if isinstance(radius, bool) or not isinstance(radius, (int, float, np.floating, np.integer)):
        raise ParameterError(f"stop_radius must be a positive number, got {radius!r}")
    r = float(radius)
    if not (math.isfinite(r) and r > 0):
        raise ParameterError(f"stop_radius must be a positive number, got {radius!r}")
    c = np.ravel(np.asarray(center if center is not None else (), dtype=np.float64))
    if c.shape != (2,) or not np.isfinite(c).all():
        raise ParameterError("stop_center must be the two finite numbers (z1, z2) of the "
                             f"centre, got {center!r}")
    return r, (float(c[0]), float(c[1]))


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
        Its source: CasADi's C for the loop, the configuration prelude and
        ``stepper.c`` (:data:`STEPPER_C`, read now).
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
    kinds: list[int] = []
    if compiled.guards is not None:
        g = compiled.guards
        funcs.append(ca.Function("ss_guards", [compiled.x, compiled.p],
                                 g.call([compiled.x, compiled.p])))
        kinds = [1 if k == "positive" else 0 for k in compiled.guard_kinds]
        if len(kinds) != int(g.size1_out(0)):
            raise ValueError("the guards and their kinds differ in number")
    mode = TRIG_MODES[trig_mode] if use_trig else 0
    sizes = {k: max(getattr(f, k)() for f in funcs) for k in ("sz_arg", "sz_res", "sz_iw",
                                                             "sz_w")}
    # every generated symbol is internal (so it is inlined); only ss_dop853 is exported
    source = ("#define _GNU_SOURCE\n#define CASADI_SYMBOL_EXPORT\n"
              + _GENERATED_C.format(source=c_source(funcs))
              + _prelude(n, m, angles, dither, kinds, mode, sizes)
              + STEPPER_C.read_text())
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
        Without a C compiler (see :func:`sourceseek.numeric.cbuild.find_c_compiler`).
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
# The classical RK4: one step for any arithmetic, and sample intervals in CasADi
# --------------------------------------------------------------------------

def rk4_step(f: Callable[[Any, Any], Any], t: Any, x: Any, h: Any) -> Any:
    """One step of the classical Runge-Kutta method: the toolkit's only RK4.

    ``k1 = f(t, x)``, ``k2 = f(t + h/2, x + h/2 k1)``, ``k3 = f(t + h/2,
    x + h/2 k2)``, ``k4 = f(t + h, x + h k3)``; the step is ``x + h/6 (k1 +
    2 k2 + 2 k3 + k4)`` ([2] Sec. II.1). Only ``+``, ``*`` and ``/`` are used,
    so the step works on whatever `f` computes with: floats, NumPy arrays (a
    batch in columns), CasADi SX or MX expressions (a step to be generated
    into C).

    Parameters
    ----------
    f : callable
        ``f(t, x)``, the right-hand side, with the inputs that are held over
        the step bound in it.
    t : float, numpy.ndarray or casadi.SX or casadi.MX
        Time at the start of the step [s].
    x : numpy.ndarray or casadi.SX or casadi.MX
        State at the start of the step.
    h : float or casadi.SX or casadi.MX
        Step [s].

    Returns
    -------
    numpy.ndarray or casadi.SX or casadi.MX
        The state at ``t + h``, of the type and shape of `x`.
    """
    h2 = h / 2
    k1 = f(t, x)
    k2 = f(t + h2, x + h2 * k1)
    k3 = f(t + h2, x + h2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_function(compiled, nsub: int, chunk: int) -> ca.Function:
    """RK4 over `chunk` sample intervals with `nsub` steps each, as one CasADi function.

    The step is :func:`rk4_step` on the generated right-hand side, as an SX
    function; ``mapaccum`` repeats it `nsub` times per sample interval (the
    j-th step of the interval starting at ``t_k`` starts at ``t_k + j h``) and
    the interval `chunk` times. Angles are wrapped into [-pi, pi) after every
    step and their whole turns accumulated apart.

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
    angles = tuple(compiled.angle_states)
    na = len(angles)
    two_pi = 2.0 * math.pi
    p = compiled.p
    x = ca.SX.sym("x", n)
    turns = ca.SX.sym("turns", na)
    tk = ca.SX.sym("tk")
    j = ca.SX.sym("j")
    h = ca.SX.sym("h")
    xn = rk4_step(lambda tt, xx: compiled.f.call([tt, xx, p])[0], tk + j * h, x, h)
    parts = [xn[i] for i in range(n)]
    tn = []
    for a_i, a in enumerate(angles):
        kk = ca.floor((xn[a] + math.pi) / two_pi)
        parts[a] = xn[a] - two_pi * kk
        tn.append(turns[a_i] + kk)
    step = ca.Function("rk4_step", [ca.vertcat(x, turns), tk, j, h, p],
                       [ca.vertcat(*parts, *tn)])
    inner = step.mapaccum("rk4_interval", nsub)
    # one sample interval
    xw = ca.MX.sym("xw", n + na)
    t0 = ca.MX.sym("t0")
    hm = ca.MX.sym("h")
    pm = ca.MX.sym("p", p.numel())
    a1 = inner(xw, ca.repmat(t0, 1, nsub), ca.DM(np.arange(nsub)).T, ca.repmat(hm, 1, nsub),
               ca.repmat(pm, 1, nsub))[:, -1]
    y = ca.vertcat(*[a1[i] + (two_pi * a1[n + angles.index(i)] if i in angles else 0)
                     for i in range(n)])
    interval = ca.Function("rk4_sample", [xw, t0, hm, pm], [a1, y])
    outer = interval.mapaccum("rk4_chunk", chunk)
    # the exported function
    xw_in = ca.MX.sym("xw", n)
    tw_in = ca.MX.sym("turns", na)
    ts = ca.MX.sym("t0")
    dt = ca.MX.sym("dt")
    tks = ts + dt * ca.DM(np.arange(chunk)).T
    acc, Y = outer(ca.vertcat(xw_in, tw_in), tks, ca.repmat(dt / nsub, 1, chunk),
                   ca.repmat(pm, 1, chunk))
    acc = acc[:, -1]
    return ca.Function(f"ss_rk4_{compiled.name}_{nsub}_{chunk}", [xw_in, tw_in, ts, dt, pm],
                       [acc[:n], acc[n:n + na], Y], ["xw", "turns", "t0", "dt", "p"],
                       ["xw_next", "turns_next", "X"])
