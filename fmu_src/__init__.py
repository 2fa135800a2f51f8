"""The FMU scripts, built into FMI 2.0 co-simulation FMUs by ``build_fmu.py``."""
