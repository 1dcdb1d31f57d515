"""Sweeps: many initial conditions, gains or dither frequencies, locally or on Dask.

One function, :func:`sweep`, runs a batch of members of one closed loop (each
member an initial condition and a parameter set). Without a scheduler it runs
in-process on the compiled integrator, using every core. Given
``scheduler="tcp://host:port"`` it splits the batch into chunks of compiled-
batch size and runs each chunk as one task on a Dask distributed cluster; the
workers receive the generated C source of the integrator (plain data), compile
it once into their own cache and load it. Members are integrated independently
by the same code, so the results do not depend on where or in which chunks they
ran: a cluster run equals the local run exactly (on workers with the same
compiler and architecture).

A stop radius (``stop_radius``, ``stop_center``: keyword-only, default none)
asks the compiled DOP853 to stop each member at the first point of its
solution (the start or an accepted step) whose position (z1, z2) lies farther
than the radius from the centre, with the status ``escaped``
(:data:`sourceseek.numeric.integrators.STATUS`); such a member is listed in
``failures`` with cause ``"escaped"``, the time and the state of the stop, and
its samples after the stop are NaN. The option travels to the Dask tasks like
the tolerances. In-process a sweep is
:func:`~sourceseek.numeric.simulate.integrate_batch`, stop disk included.

Pointing at a real cluster: start a scheduler (``dask scheduler``) and workers
(``dask worker tcp://host:8786 --nthreads 1`` per core, in an environment
where ``sourceseek`` is installed and a C compiler is on the ``PATH``), then
pass ``scheduler="tcp://host:8786"`` (CLI: ``--scheduler``, or set
``$SOURCESEEK_SCHEDULER``).

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import socket
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sourceseek.core.errors import ParameterError, SourceseekError
from sourceseek.numeric import integrators
from sourceseek.numeric.simulate import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    ERROR_ESTIMATE_FACTOR,
    METHODS,
    Batch,
    batch_result,
    broadcast_members,
    check_run_settings,
    initial_states,
    integrate_batch,
    run_kernel,
)

__all__ = [
    "DEFAULT_CHUNK",
    "SchedulerError",
    "SweepError",
    "add_scheduler_option",
    "connect",
    "grid",
    "sweep",
]

#: Members per Dask task: large enough that a task's fixed cost (tens of
#: milliseconds) is small against its integration, small enough to balance.
DEFAULT_CHUNK = 32


class SchedulerError(SourceseekError):
    """No Dask scheduler could be reached at the given address (or it has no worker)."""

    exit_status = 3
    #: A connection attempt that was given up on may leave a half-built Dask client
    #: whose finalizer prints at exit; the command line ends the process at once.
    exit_immediately = True


class SweepError(SourceseekError):
    """A task of a sweep failed on the cluster (integration failures are per member)."""

    exit_status = 3


def add_scheduler_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--scheduler tcp://HOST:PORT`` to a verb (default ``$SOURCESEEK_SCHEDULER``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The verb's parser; ``args.scheduler`` is then None (run locally) or
        the address.
    """
    parser.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT",
        default=os.environ.get("SOURCESEEK_SCHEDULER") or None,
        help="run the sweep on this Dask distributed scheduler (default: in-process on "
             "every core; also $SOURCESEEK_SCHEDULER)")


#: The address forms a scheduler may take: ``tcp://HOST:PORT`` (or ``HOST:PORT``).
_ADDRESS = re.compile(r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:]+\]|"
                      r"[A-Za-z0-9._-]+):(?P<port>[0-9]{1,5})$")


def parse_scheduler_address(scheduler: str) -> tuple[str, int]:
    """Host and port of a scheduler address, checked before any connection.

    Parameters
    ----------
    scheduler : str
        ``tcp://HOST:PORT`` or ``HOST:PORT``.

    Returns
    -------
    (str, int)
        The host and the port.

    Raises
    ------
    ParameterError
        For any other form (another protocol such as ``tls://`` or ``ucx://``, which
        need configuration this toolkit does not pass, a missing or invalid port, text
        that is not an address): bad input, exit status 2.
    """
    m = _ADDRESS.match(scheduler.strip()) if isinstance(scheduler, str) else None
    if m is None:
        raise ParameterError(f"{scheduler!r} is not a scheduler address (expected "
                             "tcp://HOST:PORT)")
    scheme = (m.group("scheme") or "tcp").lower()
    if scheme != "tcp":
        raise ParameterError(f"scheduler {scheduler}: the {scheme}:// protocol is not supported "
                             "(use tcp://HOST:PORT)")
    port = int(m.group("port"))
    if not 1 <= port <= 65535:
        raise ParameterError(f"scheduler {scheduler}: port {port} is not in 1..65535")
    return m.group("host").strip("[]"), port


def connect(scheduler: str, *, timeout: float = 10.0, workers_timeout: float | None = None):
    """A Dask client connected to `scheduler`, with at least one worker.

    Every step is bounded in time: the TCP connection and the Dask handshake
    (together at most `timeout`; a listener that accepts the connection but never
    answers, or answers with something that is not Dask, is given up on), and the
    wait for a first worker (`workers_timeout`).

    Parameters
    ----------
    scheduler : str
        Address, e.g. ``"tcp://10.0.0.5:8786"``.
    timeout : float
        Seconds to wait for the scheduler's answer.
    workers_timeout : float, optional
        Seconds to wait for a first worker (default: `timeout`).

    Returns
    -------
    distributed.Client

    Raises
    ------
    SchedulerError
        One line naming the address tried, when it cannot be reached, does not
        answer as a Dask scheduler, or has no worker.
    """
    host, port = parse_scheduler_address(scheduler)
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - an optional dependency
        raise SchedulerError(f"cannot use the Dask scheduler {scheduler}: dask.distributed is "
                             f"not installed ({exc}); pip install -e \".[distributed]\"") from None
    try:  # refused or unroutable addresses fail here, fast
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        why = exc.strerror or str(exc) or type(exc).__name__
        raise SchedulerError(f"no Dask scheduler reachable at {scheduler} "
                             f"(tried for {timeout:g} s): {why}") from None
    box: dict[str, Any] = {}

    def handshake() -> None:
        try:
            box["client"] = Client(f"tcp://{host}:{port}" if ":" not in host
                                   else f"tcp://[{host}]:{port}", timeout=timeout,
                                   set_as_default=False)
        except BaseException as exc:  # reported by the caller's thread
            box["error"] = exc

    t = threading.Thread(target=handshake, name="sourceseek-dask-connect", daemon=True)
    t.start()
    t.join(timeout + 2.0)
    if t.is_alive() or "error" in box:
        err = box.get("error")
        why = ("no answer" if err is None else type(err).__name__ if not str(err)
               else str(err).splitlines()[0][:80])
        raise SchedulerError(f"the address {scheduler} accepted the connection but did not "
                             f"answer as a Dask scheduler within {timeout:g} s ({why})")
    client = box["client"]
    try:
        client.wait_for_workers(1, timeout=timeout if workers_timeout is None
                                else workers_timeout)
    except Exception:
        _close_quietly(client)
        raise SchedulerError(f"the Dask scheduler at {scheduler} has no worker (waited "
                             f"{timeout if workers_timeout is None else workers_timeout:g} s; "
                             "start one with: dask worker " + scheduler + ")") from None
    return client


def _close_quietly(client) -> None:
    """Close a client (a closed client's finalizer has nothing left to report at exit)."""
    with contextlib.suppress(Exception):
        client.close(timeout=2)


def grid(ics: np.ndarray | Sequence[Sequence[float]] | None = None,
         **values: Sequence[float]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The Cartesian product of initial conditions and parameter values.

    Parameters
    ----------
    ics : array_like, optional
        Initial conditions ``(z1_0, z2_0, theta_0 [deg])``, shape (K, 3).
    **values : sequence of float
        Values of each swept parameter, e.g. ``omega0=[10, 30, 100]``.

    Returns
    -------
    ics : numpy.ndarray
        Shape (B, 3), B = K * product of the value counts; the initial
        condition varies fastest.
    params : dict of str to numpy.ndarray
        Each swept parameter, shape (B,).

    Examples
    --------
    >>> ics, vals = grid([(1, 1, 0), (2, 0, 90)], omega0=[10, 100])
    >>> ics.shape, vals["omega0"].tolist()
    ((4, 3), [10.0, 10.0, 100.0, 100.0])
    """
    ic = np.atleast_2d(np.asarray(ics if ics is not None else [(0.0, 0.0, 0.0)], dtype=float))
    names = list(values)
    axes = [np.asarray(values[k], dtype=float).ravel() for k in names]
    mesh = np.meshgrid(*axes, np.arange(ic.shape[0]), indexing="ij") if axes else \
        [np.arange(ic.shape[0])]
    idx = mesh[-1].ravel()
    out = {k: m.ravel() for k, m in zip(names, mesh[:-1], strict=True)}
    return ic[idx], out


def sweep(
    compiled,
    ics,
    params,
    T: float,
    *,
    samples: int = 2000,
    method: str = "dop853",
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    max_steps: int = 200_000,
    error_estimate: bool = False,
    scheduler: str | None = None,
    chunk_size: int | None = None,
    threads: int | None = None,
    connect_timeout: float = 10.0,
    stop_radius: float | None = None,
    stop_center: Sequence[float] | None = None,
) -> Batch:
    """Integrate a batch of members locally (default) or on a Dask cluster.

    Parameters
    ----------
    compiled : CompiledLoop
        From :func:`sourceseek.codegen.generate.compile_closed_loop` (e.g.
        ``resolve_setup(...).compiled``).
    ics : array_like
        Initial conditions ``(z1_0 [m], z2_0 [m], theta_0 [deg])``, shape (3,)
        or (B, 3).
    params : mapping or sequence of mappings
        Parameter values by name, each a float or a sequence of B floats (a
        sweep over gains or omega0); or B mappings. See :func:`grid`.
    T : float
        Horizon [s].
    samples : int
        Samples per trajectory, evenly spaced from 0 to T.
    method : str
        Integration method (see :data:`sourceseek.numeric.simulate.METHODS`); on a
        cluster only ``"dop853"``.
    rtol, atol : float
        Tolerances.
    max_steps : int
        Maximum steps between two samples.
    error_estimate : bool
        Also estimate each member's global error.
    scheduler : str, optional
        ``"tcp://host:port"`` of a Dask scheduler; None runs in-process.
    chunk_size : int, optional
        Members per task (default :data:`DEFAULT_CHUNK`).
    threads : int, optional
        Threads of the local run (default: the usable cores).
    connect_timeout : float
        Seconds to wait for the scheduler.
    stop_radius : float, optional
        Stop radius R [m]: each member is stopped, with the status
        ``escaped``, at the first point (its start or an accepted step) where
        its distance to `stop_center` exceeds R, as in
        :func:`~sourceseek.numeric.simulate.integrate_batch` (which runs it
        in-process; on a cluster each task runs the same kernel). Only with
        ``method="dop853"`` and the compiled kernel. Default None: no stop.
    stop_center : sequence of float, optional
        The centre (z1, z2) [m] of the stop disk, shape (2,) (e.g. the
        source); required with `stop_radius`.

    Returns
    -------
    Batch
        Failed members are listed in ``failures``, and so are the members
        stopped beyond the stop radius (cause ``"escaped"``, with the time and
        state of the stop); the others are kept.

    Raises
    ------
    SchedulerError
        When `scheduler` cannot be reached.
    SweepError
        When a task fails on the cluster (e.g. a worker without a C compiler).
    ParameterError
        On bad arguments (a stop radius with another method than dop853, or without a
        C compiler in-process, included).
    """
    if scheduler is None:
        return integrate_batch(compiled, ics, params, T, samples=samples, method=method,
                               rtol=rtol, atol=atol, max_steps=max_steps,
                               error_estimate=error_estimate, threads=threads,
                               stop_radius=stop_radius, stop_center=stop_center)
    stop = integrators.check_stop_disk(stop_radius, stop_center)
    if method != "dop853":
        raise ParameterError(f"method {method!r} runs only in-process; on a Dask cluster "
                             "use method='dop853'")
    if method not in METHODS:  # pragma: no cover - guarded above
        raise ParameterError(f"unknown integration method {method!r}")
    T = check_run_settings(T, samples, rtol, atol)
    chunk = int(chunk_size or DEFAULT_CHUNK)
    if chunk < 1:
        raise ParameterError(f"chunk_size must be >= 1, got {chunk_size!r}")
    ic, P = broadcast_members(compiled, ics, params)
    B = ic.shape[0]
    X0 = initial_states(compiled, ic, P)
    tgrid = np.linspace(0.0, float(T), int(samples))
    spec = integrators.kernel_spec(compiled)
    client = connect(scheduler, timeout=connect_timeout)
    start = time.perf_counter()
    try:
        edges = list(range(0, B, chunk)) + [B]
        spec_f = client.scatter(spec, broadcast=True)  # the C source travels once per worker
        futures = [client.submit(_run_chunk, spec_f, X0[a:b], P[a:b], tgrid, rtol, atol,
                                 max_steps, error_estimate, stop=stop, pure=False)
                   for a, b in zip(edges[:-1], edges[1:], strict=True)]
        try:
            parts = client.gather(futures)
        except Exception as exc:  # a worker's failure, e.g. no C compiler there
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SweepError(f"the sweep failed on the cluster at {scheduler}: "
                             f"{type(exc).__name__}: {why}") from None
    finally:
        client.close()
    wall = time.perf_counter() - start
    out = {k: np.concatenate([part[k] for part in parts]) for k in parts[0]}
    solver: dict[str, Any] = {
        "method": "dop853", "rtol": rtol, "atol": atol, "wall_time_s": wall,
        "scheduler": scheduler, "chunks": len(parts), "chunk_size": chunk,
        "n_steps": out["n_steps"], "n_rhs": out["n_rhs"], "n_rejected": out["n_rejected"],
        "members": B, "compiled": "on the workers", "trig_mode": spec.trig_mode}
    if error_estimate:
        solver["error_reference"] = f"dop853 with rtol, atol / {ERROR_ESTIMATE_FACTOR:g}"
    return batch_result(compiled, tgrid, ic, P, X0, out, solver, error_estimate=error_estimate,
                        stop=stop)


def _run_chunk(spec: integrators.KernelSpec, X0: np.ndarray, P: np.ndarray, tgrid: np.ndarray,
               rtol: float, atol: float, max_steps: int, error_estimate: bool, *,
               stop: integrators.StopDisk | None = None) -> Mapping[str, np.ndarray]:
    """One Dask task: compile (or load) the kernel on the worker, integrate its members."""
    kernel = integrators.load_kernel(spec)
    return run_kernel(kernel, X0, P, tgrid, rtol, atol, max_steps, error_estimate, threads=1,
                      angle_states=kernel.spec.angle_states, stop=stop)
