"""Studies: computations over the model that return results.

Sec. V, the averaging error, the drive, the lab, certification of fields, the
claims audit.
"""
