"""Fault injection: scripted instrument, wire and link faults (``hil-bridge run --faults FILE.toml``,
rig ``[[fault]]`` tables, ``hil-bridge faults list``).

* :mod:`~hil_bridge.faults.catalog`: every fault, its level, parameters and meaning (one table);
* :mod:`~hil_bridge.faults.script`: the timeline format and its validation;
* :mod:`~hil_bridge.faults.sample`: sample-level faults (a run-loop sample hook);
* :mod:`~hil_bridge.faults.wire`: byte- and link-level faults (transport wrappers);
* :mod:`~hil_bridge.faults.log`: the record of every injection (summary, ``faults.csv``);
* :mod:`~hil_bridge.faults.peer`: the run-loop peer that installs them.

Importing this package loads only the catalog and the script format (rigs use them).
"""

from hil_bridge.faults.catalog import FAULTS, FaultKind, Param
from hil_bridge.faults.script import FaultScript, FaultSpec, load_fault_script, parse_fault_tables

__all__ = ["FAULTS", "FaultKind", "FaultScript", "FaultSpec", "Param", "load_fault_script", "parse_fault_tables"]
