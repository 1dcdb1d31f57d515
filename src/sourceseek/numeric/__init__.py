"""The numeric world: integration, sweeps, metrics, sensors, interval arithmetic, certification.

Import rule (tested): no module here imports SymPy at import time; closed loops
arrive already generated (by :mod:`sourceseek.codegen`).
"""
