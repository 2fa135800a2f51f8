"""J of eq. 51 has one unit everywhere: "1". Each weight of eq. 23 carries the inverse unit of its
squared signal, so the integrand is dimensionless and the mean over time (1/Tf int ... dt, or eq. 51's
cost of one sample over Ts) is too: not "1/s"."""

import zipfile
from xml.etree import ElementTree as ET

from suspension_preview.fmi import native
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.sweeps.cells import columns


def test_the_sweep_columns_say_1():
    units = {c.name: c.unit for c in columns("analytic")}
    assert units["performance_index"] == units["closed_loop_performance_index"] == "1"


def _unit_in(path):
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    [variable] = [v for v in root.iter("ScalarVariable") if v.get("name") == "performance_index"]
    return variable.find("Real").get("unit")


def test_both_controller_fmus_say_1(fmu_dir, native_dir):
    assert _unit_in(fmu_paths(fmu_dir)["controller"]) == "1"
    assert _unit_in(native.native_paths(native_dir)["controller"]) == "1"
