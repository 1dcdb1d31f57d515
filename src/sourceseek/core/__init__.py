"""Plain Python shared by every world: errors, parameter sets, readings, limits, paths, outputs.

Nothing here imports SymPy, NumPy, CasADi or python-control.
"""
