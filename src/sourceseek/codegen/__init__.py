"""The only bridge from SymPy to numbers: NumPy and CasADi functions, generated C, intervals.

:mod:`sourceseek.codegen.generate` turns the symbolic model into NumPy and CasADi
functions and C source; :mod:`sourceseek.codegen.interval` into outward-rounded
interval functions.
"""
