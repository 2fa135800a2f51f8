"""The loop as one importable system: SSP 1.0 files (System Structure and Parameterization).

An ``.ssp`` is a zip archive with

* ``SystemStructure.ssd``: the components (one FMU each, ``type="application/x-fmu-sharedlibrary"``
  written out), their connectors (every input, output and non-String parameter of the FMU, with its
  type and unit from the FMU's model description; an Enumeration typed by its SimpleType, declared
  in the SSD's ``Enumerations``), every connection (the loop's are the equal-name wiring the master
  uses, written out), the unit definitions and the default experiment (start, stop);
* ``resources/<fmu>.fmu``: the FMUs;
* ``resources/<component>.ssv``: one SSP 1.0 parameter set per component, bound to it without a
  prefix, so a parameter's name is the FMU variable's name. All sets share one name (the
  scenario's): ecos applies a set by name (``--parameterSet``) across components, libcosim the
  first set of each component, OMSimulator every binding.

The loop's components are named :data:`COMPONENTS` (``road_model``, ``controller_model``,
``plant_model``), never a first part of a parameter key. The step size is where each master reads
it: libcosim's ``osp:FixedStepAlgorithm baseStepSize`` in the default experiment, OMSimulator's
``oms:FixedStepMaster stepSize`` in the system's ``org.openmodelica`` annotation (ecos's command
line takes ``--stepSize``). The system's annotations also hold the scenario keys no FMU has.
Component sources are ``resources/<fmu>.fmu``, or, with ``proxyfmu=True``,
``proxyfmu://localhost?file=resources/<fmu>.fmu``: ecos then runs each FMU in a ``proxyfmu`` process
of its own (only ecos reads such sources). docs/ssp.md says how each tool runs the file.

The package holds one module per job:

* :mod:`.names`: the namespaces, members, annotations and component names the file uses;
* :mod:`.write`: :func:`write_loop` (a scenario's loop) and :func:`write_ssp` (any FMUs, with
  :class:`SystemOptions`);
* :mod:`.read`: :func:`read_system` reads one back for :mod:`suspension_preview.commands.system_run`: the
  archive and its FMUs read by :mod:`..archive` (limits on sizes, no member that leaves its folder,
  no link, no XML with a DTD), validated against the SSP 1.0 schemas shipped in fmpy, the FMUs
  extracted, every connector, connection and parameter checked against the FMUs' model
  descriptions (:class:`~suspension_preview.common.errors.SspError`, one line, naming the file and the
  element);
* :mod:`.loop`: :func:`loop_of` tells whether a system is the project's own loop and, if so, which
  scenario its parameter values describe.
"""

from .loop import loop_of
from .names import COMPONENTS, LOOP_NAME, LOOP_ORDER, NS, SSD
from .read import Component, System, read_system
from .write import SystemOptions, ssv_values, write_loop, write_ssp

__all__ = ["COMPONENTS", "LOOP_NAME", "LOOP_ORDER", "NS", "SSD", "Component", "System", "SystemOptions", "loop_of",
           "read_system", "ssv_values", "write_loop", "write_ssp"]
