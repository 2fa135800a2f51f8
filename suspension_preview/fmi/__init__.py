"""FMI glue: the pythonfmu base class of the three FMUs, their build, and host-side helpers.

The mathematics lives in the parent package and never imports this one.
"""
