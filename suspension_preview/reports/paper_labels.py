"""The labels of the reproduction's report: the paper's tables and their titles, the symbols, scales and units its
tables print the signals with."""

from ..core.signals import SIGNALS

#: The paper's tables in order, with their titles.
TITLES = {"table1": "Table 1: delay 0.05 s, varying preview", "table2": "Table 2: delay 0.3 s, varying preview",
          "table3": "Table 3: preview 0.1 s, varying delay", "table4": "Table 4: preview 0.3 s, varying delay"}

#: Signal -> (the paper's symbol, display scale, decimals) in the tables.
DISPLAY = {"body_acceleration": ("z̈s", 1.0, 3), "suspension_travel": ("zs−zu", 100.0, 2),
           "tire_deflection": ("zu−z0", 100.0, 2), "control_force": ("u", 1.0, 0)}
_PREFIX = {1.0: "", 100.0: "c"}
#: Unit of the RMS body acceleration the claims quote (as printed for people).
ACCELERATION = SIGNALS["body_acceleration"].label


def table_unit(signal):
    """Unit of ``signal`` as the tables print it (``m/s²``, ``cm``)."""
    _, scale, _ = DISPLAY[signal]
    return (_PREFIX[scale] + SIGNALS[signal].label).replace("^2", "²")
