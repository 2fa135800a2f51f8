"""The C sources of the native FMUs (src: the numerical core, fmi: the FMI 2.0 framework and the models), installed as package data."""
