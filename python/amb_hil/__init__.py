"""The amb-hil emulator from Python: start it, stop it, read its results, assert on them.

* :class:`Emulator` starts ``amb-hil run`` (lock-step or real time) with a rig, a scenario,
  an interface and a log folder; :meth:`Emulator.stop` (SIGTERM) or :meth:`Emulator.wait`
  give a :class:`Run`.
* :class:`Run` holds the :class:`Summary` (typed), the :class:`Telemetry` (numpy arrays by
  column name, with units) and the expectations as asserts (``run.expect_no_trip()``,
  ``run.peak_displacement("upper") < 50e-6``, ...).
* :func:`read_summary`, :func:`read_telemetry`, :func:`read_sensitivity` read the files of a
  run or of ``amb-hil commission sensitivity``.
* The pytest plugin (``amb_hil.pytest_plugin``, registered on install) gives the ``amb_hil``
  fixture, which starts emulators and controllers for a test and stops them afterwards.
"""

from .emulator import Controller, Emulator, EmulatorError, Run, find_binary
from .results import (
    Axis,
    Sensitivity,
    Summary,
    Telemetry,
    Trip,
    read_sensitivity,
    read_summary,
    read_telemetry,
)

__all__ = [
    "Axis",
    "Controller",
    "Emulator",
    "EmulatorError",
    "Run",
    "Sensitivity",
    "Summary",
    "Telemetry",
    "Trip",
    "find_binary",
    "read_sensitivity",
    "read_summary",
    "read_telemetry",
]
__version__ = "0.1.0"
