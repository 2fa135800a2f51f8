"""The FMI layer: the pythonfmu base class of the three FMUs and their builds, the native family's generated tables
and binaries, the fmpy master with its compiled loop and pacing, the controlled-then-passive co-simulation, the wired
system and the SSP files. The only layer that imports fmpy and pythonfmu; it imports :mod:`..common` and
:mod:`..core`, and nothing above it imports it but the sweeps and the commands.
"""
