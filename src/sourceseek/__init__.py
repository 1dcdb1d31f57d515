"""sourceseek: a paper on source seeking with unicycle robots, made checkable.

The public API is re-exported here; each name is imported from its module on
first use, so that ``import sourceseek`` stays cheap (the command line starts
without SymPy or NumPy). See ``ARCHITECTURE.md`` for the map of packages.

>>> import sourceseek
>>> sourceseek.get_parameter_set("esc_quadratic").values["k2"]
20.0

References
----------
.. [1] T. Li, B. Jayawardhana, A. M. Kamat, A. G. P. Kottapalli, "Source Seeking
   Control of Unicycle Robots with 3D-printed Flexible Piezoresistive Sensors".
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_EXPORTS = {
    # the notebook layer
    "simulate": "sourceseek.api",
    "prove": "sourceseek.api",
    "resolve_setup": "sourceseek.api",
    "warnings_for": "sourceseek.api",
    # names, parameters, readings
    "Reading": "sourceseek.core.readings",
    "get_parameter_set": "sourceseek.core.params",
    "get_field": "sourceseek.symbolic.fields",
    # the model
    "gradient_closed_loop": "sourceseek.symbolic.model",
    "esc_closed_loop": "sourceseek.symbolic.model",
    "compile_closed_loop": "sourceseek.codegen.generate",
    # integration
    "integrate": "sourceseek.numeric.simulate",
    "integrate_batch": "sourceseek.numeric.simulate",
    "sweep": "sourceseek.numeric.sweep",
    # studies
    "check_field": "sourceseek.studies.claims",
    "averaging_error_sweep": "sourceseek.studies.averaging_error",
    "averaging_models": "sourceseek.studies.averaging_error",
    "validity_map": "sourceseek.studies.averaging_map",
    "field_orders": "sourceseek.studies.averaging_map",
    "unlocked_error": "sourceseek.studies.averaging_regimes",
    "dither_a_error": "sourceseek.studies.averaging_regimes",
    "drive_study": "sourceseek.studies.drive_loop",
    "analyze_fan": "sourceseek.studies.fan",
    "monte_carlo": "sourceseek.studies.lab",
    "run_audit": "sourceseek.studies.audit",
    "basins_study": "sourceseek.studies.basins",
    "compare_laws": "sourceseek.studies.compare",
    "peer_examples": "sourceseek.studies.compare",
    # the report
    "build_report": "sourceseek.report.build",
    "run_figure": "sourceseek.report.figures",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'sourceseek' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
