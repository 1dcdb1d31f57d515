"""The washout filter s/(s+h) of the ESC law: Bode data, step response, discretization.

For every ESC setting of the paper (each parameter set and omega0 sweep of
:mod:`sourceseek.core.params`): the gain and phase of the washout at omega0; the
cross-check of its state-space form against the washout state the ESC loop
integrates; its step response against ``exp(-h t)``; its Tustin and ZOH
discretizations at the wheel loop's 50 ms and the orders of their errors at
omega0, fitted over a band of sample times. One figure: ``washout_bode``.

Run standalone: ``python analysis/washout_filter.py [--quick] [--out DIR]``.

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import control as ct
import numpy as np

from sourceseek.core.params import NEXUS_WHEEL_LOOP_PERIOD, PARAMETER_SETS
from sourceseek.report.figsave import save_figure
from sourceseek.report.sections import script_arguments
from sourceseek.studies import drive as D
from sourceseek.symbolic import model
from sourceseek.symbolic import symbols as S


def _orders(h: float, omega0: float, Ts: np.ndarray) -> dict[str, object]:
    tustin: list[float] = []
    zoh: list[float] = []
    zoh_gain: list[float] = []
    tustin_gain: list[float] = []
    Hc = complex(D.washout_tf(h)(1j * omega0))
    for T in Ts:
        tustin.append(abs(D.discrete_phase_error(h, omega0, T, "tustin")))
        zoh.append(abs(D.discrete_phase_error(h, omega0, T, "zoh")))
        for method, acc in (("zoh", zoh_gain), ("tustin", tustin_gain)):
            Hd = complex(D.washout_discrete(h, T, method)(np.exp(1j * omega0 * T)))
            acc.append(abs(abs(Hd) / abs(Hc) - 1))

    def slope(y):
        return float(np.polyfit(np.log(Ts), np.log(y), 1)[0])

    return {"h": h, "omega0": omega0, "Ts": Ts.tolist(),
            "tustin_phase_error_deg": tustin, "zoh_phase_error_deg": zoh,
            "tustin_gain_error": tustin_gain, "zoh_gain_error": zoh_gain,
            "order_tustin_phase": slope(tustin), "order_tustin_gain": slope(tustin_gain),
            "order_zoh_phase": slope(zoh), "order_zoh_gain": slope(zoh_gain)}


def run(*, quick: bool = False, out: str | Path | None = None) -> dict:
    """Compute the washout study.

    Parameters
    ----------
    quick : bool
        Fewer sample times in the order fits.
    out : path-like, optional
        Folder for ``washout_filter.json`` and the figure (PNG and PDF).

    Returns
    -------
    dict
        ``table`` (one row per ESC setting), ``state_space`` (per h: the
        largest frequency-response difference to s/(s+h) and the matrices
        against the model's), ``step`` (per h: the largest deviation from
        exp(-h t)), ``orders`` (fitted error orders), ``bode`` (per h).
    """
    hs = sorted({ps["h"] for ps in PARAMETER_SETS.values() if ps.law == "esc"})
    # the discretization table at the Nexus wheel loop's sample time ([1] Sec. VI.A robot)
    table = D.washout_table(NEXUS_WHEEL_LOOP_PERIOD)
    om = np.logspace(-3, 3, 61)
    ss_check, step = {}, {}
    for h in hs:
        ss = D.washout_ss(h)
        diff = np.abs(ct.frequency_response(ss, om).frdata
                      - ct.frequency_response(D.washout_tf(h), om).frdata).max()
        mats = [float(m.subs({S.h: h})[0, 0]) for m in model.washout_state_space()]
        ss_check[f"{h:g}"] = {"max_frequency_response_difference": float(diff),
                              "matrices": [float(ss.A[0, 0]), float(ss.B[0, 0]),
                                           float(ss.C[0, 0]), float(ss.D[0, 0])],
                              "model_matrices": mats,
                              "same_matrices": bool(np.allclose(
                                  [ss.A[0, 0], ss.B[0, 0], ss.C[0, 0], ss.D[0, 0]], mats))}
        t = np.linspace(0.0, 5.0 / h, 201)
        y = np.ravel(D.washout_step(h, t).outputs)
        step[f"{h:g}"] = float(np.abs(y - np.exp(-h * t)).max())
    Ts = np.logspace(-4, -2, 5 if quick else 9)
    orders = [_orders(3.0, 10.0, Ts), _orders(0.5, 1.5, Ts)]
    bode = {f"{h:g}": {k: v.tolist() for k, v in D.washout_bode(h).items()} for h in hs}
    res = {"sample_time": NEXUS_WHEEL_LOOP_PERIOD, "table": table, "state_space": ss_check,
           "step": step, "orders": orders, "bode": bode}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "washout_filter.json").write_text(json.dumps(res, indent=1) + "\n")
        save_figure(figure_bode(res), out, "washout_bode")
    return res


def figure_bode(res: dict):
    """Bode plot of s/(s+h) for each h of the paper, with each setting's omega0 marked.

    `res` is the result of :func:`run`; returns a :class:`matplotlib.figure.Figure`
    (saved as ``washout_bode`` by :func:`run` and by the drive section).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 5.2))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for h, b in res["bode"].items():
        (line,) = ax1.semilogx(b["omega"], b["gain_db"], label=f"h = {h} rad/s")
        ax2.semilogx(b["omega"], b["phase_deg"], color=line.get_color())
        rows = [r for r in res["table"] if f"{r['h']:g}" == h]
        ax1.plot([r["omega0"] for r in rows], [20 * math.log10(r["gain"]) for r in rows], "o",
                 color=line.get_color(), ms=4)
        ax2.plot([r["omega0"] for r in rows], [r["phase_deg"] for r in rows], "o",
                 color=line.get_color(), ms=4)
    ax1.set_ylabel("gain [dB]")
    ax2.set_ylabel("phase [deg]")
    ax2.set_xlabel("frequency [rad/s]")
    ax1.set_ylim(-40, 3)
    ax1.legend(loc="lower right", fontsize=8)
    ax1.set_title("washout s/(s+h); dots: the paper's omega0")
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    a = script_arguments(__doc__, argv, out="washout_filter_out")
    res = run(quick=a.quick, out=a.out)
    for o in res["orders"]:
        print(f"h = {o['h']:g}, omega0 = {o['omega0']:g}: orders tustin phase "
              f"{o['order_tustin_phase']:.3f}, zoh phase {o['order_zoh_phase']:.3f}, zoh gain "
              f"{o['order_zoh_gain']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
