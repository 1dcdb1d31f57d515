"""Measure the averaging error of the ESC loop against the dither frequency.

For each omega0 the full closed loop (with the washout state) and two averaged
models are integrated from the same initial condition: the paper's averaged
system (Appendix, as printed) and the corrected, phase-locked averaged model.
The error is e(omega0) = max over t in [0, T] of ||zbar(t) - zhat(t)||, with
zbar the one-period moving average of the position; the order p of
e ~ omega0^(-p) is fitted for both models. ``--model`` adds the second-order
locked model (``locked2``), the unlocked (k2 a < 1) and the dither-amplitude-a
models (``unlocked``, ``dither_a``), or ``all``; each model run adds
``error_<model>`` and ``order_<model>`` to the JSON.
"""

from __future__ import annotations

from sourceseek.cli._common import (
    add_force_option,
    add_model_options,
    check_plot_file,
    emit_json,
    model_options,
    number,
    positive_number,
    warn,
)
from sourceseek.core.errors import ParameterError

NAME = "averaging"
HELP = "averaging error of the ESC loop vs omega0: the paper's and the corrected averaged models"
#: The choices of --model (kept here so that the verb's options import nothing heavy).
MODEL_CHOICES = ("paper", "locked1", "locked2", "unlocked", "dither_a", "all")
ORDER = 40


def add_arguments(p):
    """Options of ``sourceseek averaging``."""
    p.add_argument("--field", default="quadratic", metavar="NAME_OR_EXPR",
                   help="potential (default: the quadratic map of Sec. V)")
    p.add_argument("--ic", nargs=3, type=number, default=[-7.0, 6.0, 90.0],
                   metavar=("Z1", "Z2", "THETA_DEG"),
                   help="initial condition (default: -7 6 90, the first of Sec. V)")
    add_model_options(p)
    p.add_argument("--omega0", nargs="+", type=positive_number, metavar="W",
                   help="dither frequencies [rad/s] (default: 8 log-spaced from 3 to 300)")
    p.add_argument("--T", type=positive_number, default=None, metavar="SECONDS",
                   help="horizon of the comparison [s] (default 30; 4 with --map)")
    p.add_argument("--model", action="append", choices=MODEL_CHOICES, metavar="MODEL",
                   help="averaged model to measure: " + "|".join(MODEL_CHOICES)
                        + "; repeatable (default: paper and locked1, the corrected model)")
    p.add_argument("--map", action="store_true",
                   help="the validity map over (k2 a, omega0): every model of --model "
                        "(default all) on the --k2a x --omega0 grid (default 12 x 12, T = 4 s)")
    p.add_argument("--k2a", nargs="+", type=positive_number, metavar="K2A",
                   help="values of k2 a for --map (a = k2a / k2; default 12 from 0.3 to 10)")
    p.add_argument("--unbatched", action="store_true",
                   help="--map: run every integration alone on CVODES (default: each omega0 "
                        "column's full loops as one compiled DOP853 batch)")
    from sourceseek.numeric.sweep import add_scheduler_option

    add_scheduler_option(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE", help="save the log-log plot of e vs omega0")
    add_force_option(p)


def run(args) -> int:
    """Run the sweep."""
    from sourceseek.studies.averaging_error import averaging_models, resolve_models

    values, reading = model_options(args)
    if "omega0" in values:
        raise ParameterError("use --omega0 W ... for the dither frequencies, not --set omega0")
    check_plot_file(args.plot, force=args.force)
    if args.map:
        return _run_map(args, values, reading)
    if args.k2a:
        raise ParameterError("--k2a is an option of --map")
    if args.unbatched:
        raise ParameterError("--unbatched is an option of --map")
    names = resolve_models(args.model)
    res = averaging_models(args.field, tuple(args.ic), models=names, omega0=args.omega0,
                           T=30.0 if args.T is None else args.T, params=args.params,
                           set_values=values, reading=reading)
    for n in res.notes:
        warn(n)
    if args.plot:
        from sourceseek.report.figsave import write_figure
        from sourceseek.report.plots import averaging_error_figure

        write_figure(averaging_error_figure(res), args.plot, force=args.force)
    if args.json:
        emit_json({**res.to_dict(), "warnings": list(res.notes)})
    else:
        print(res.definition)
        print(f"reading {res.reading}; field {res.field}; ic {res.ic}; T = {res.T:g} s")
        print(f"{'omega0':>10} {'e_paper [m]':>14} {'e_corrected [m]':>16} {'solver [m]':>11}")
        for i, w in enumerate(res.omega0):
            def f(x):
                return "failed" if x is None else f"{x:.4g}"
            print(f"{w:>10.4g} {f(res.error_paper[i]):>14} {f(res.error_corrected[i]):>16} "
                  f"{f(res.solver_error[i]):>11}")
        def ci(x):
            return "n/a" if x is None else f"[{x[0]:.3g}, {x[1]:.3g}]"

        def od(x):
            return "n/a" if x is None else f"{x:.3g}"
        print(f"fitted order over all points (95% CI): paper {od(res.order_paper)} "
              f"{ci(res.order_paper_ci)}, corrected {od(res.order_corrected)} "
              f"{ci(res.order_corrected_ci)}")
        print(f"paper's averaged system: {res.verdict_paper}")
        print(f"  reason: {res.verdict_paper_reason}")
        print(f"corrected model: {res.verdict_corrected}")
        print(f"  reason: {res.verdict_corrected_reason}")
        spi = res.small_perturbation
        if spi:
            print(f"small-perturbation parameter {spi['quantity']} (C = {spi['C']:g}, Delta = "
                  f"{spi['Delta_definition']} = {spi['Delta']:.3g}, A = {spi['A']}): "
                  f"{min(spi['eps']):.3g} to {max(spi['eps']):.3g}, small (<= "
                  f"{spi['threshold']:g}): {spi['small']}")
        for name in res.models_run:
            if name in ("paper", "locked1"):
                continue
            mr = res.model_results[name]
            errs = ", ".join("failed" if e is None else f"{e:.4g}" for e in mr["errors"])
            print(f"{name} model: errors [m] {errs}; order {od(mr.get('order'))} "
                  f"{ci(mr.get('order_ci'))}; {mr.get('verdict', '')}")
            if not mr.get("applies", True):
                print(f"  not applicable: {mr.get('reason', '')}")
        for name, m in res.models.items():
            if m:
                print(f"{name}: law {m['law']}, reading {m['reading']}"
                      + (f" ({m['reading_note']})" if m.get("reading_note") else ""))
        for i, msg in enumerate(res.failures):
            if msg:
                print(f"omega0 = {res.omega0[i]:g}: {msg}")
    return 0


def _run_map(args, values, reading) -> int:
    """``--map``: the validity map."""
    from sourceseek.studies.averaging_map import DEFAULT_K2A, DEFAULT_MAP_OMEGA0, validity_map

    T = 4.0 if args.T is None else args.T
    vm = validity_map(args.field, tuple(args.ic), k2a=args.k2a or DEFAULT_K2A,
                      omega0=args.omega0 or DEFAULT_MAP_OMEGA0, T=T,
                      models=args.model or ("all",), params=args.params, set_values=values,
                      reading=reading, batched=not args.unbatched,
                      scheduler=None if args.unbatched else args.scheduler)
    for n in vm.notes:
        warn(n)
    if args.plot:
        from sourceseek.report.figsave import write_figure
        from sourceseek.report.plots import averaging_map_figure

        write_figure(averaging_map_figure(vm), args.plot, force=args.force)
    if args.json:
        emit_json({**vm.to_dict(), "warnings": list(vm.notes)})
        return 0
    print(f"validity map: field {vm.field}, ic {vm.ic}, T = {vm.T:g} s, k2 = {vm.k2:g}, "
          f"reading {vm.reading}")
    bt = vm.batching
    print(f"{vm.wall_time_s:.1f} s; " + (
        f"batched: {bt['batches']} batches of {bt['members']} members in all"
        + (f" on {bt['scheduler']}" if bt.get("scheduler") else " in-process")
        + f", {bt['misses']} integrations alone ({bt['method_alone']})"
        if bt.get("batched") else "unbatched: every integration alone on CVODES"))
    for m in vm.models:
        print(f"model {m}:")
        for i, x in enumerate(vm.k2a):
            o = vm.orders[m][i]
            errs = " ".join("   -   " if e is None else f"{e:7.2g}" for e in vm.errors[m][i])
            tag = "applies" if vm.applies[m][i] else "n/a"
            order = "n/a" if o["order"] is None else f"{o['order']:.3g}"
            print(f"  k2a {x:7.3g} [{tag}] {errs}  order {order} ({o['word']})")
    return 0
