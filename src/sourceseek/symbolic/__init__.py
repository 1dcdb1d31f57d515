"""The symbolic world (SymPy only).

The paper's symbols, fields, model, Lyapunov functions, averaging and proof steps.

Import rule (tested): no module here imports a numeric back end (NumPy, CasADi,
python-control, SciPy, matplotlib) at import time.
"""
