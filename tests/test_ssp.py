"""The loop as an SSP 1.0 file: its validity, other masters run from it alone, and ``run --system``.

libcosim and ecos are Jacobi masters: every FMU steps from t_k with the inputs set from the
outputs the others showed at t_k. Under the timing contract that equals our sequential master
when no output depends on an input at the same instant, i.e. when the plant's delay is at least
one sample (l >= 1; the paper's bump has l = 5); with l = 0 the plant would be fed u(k-1), a
one-step lag (tests/test_libcosim.py shows it). A master's sample after step s is the value at
t_s, which ``run`` writes in row s of result.csv.
"""

import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from suspension_preview import design, simulate
from suspension_preview.commands.cli import main
from suspension_preview.fmi.build import fmu_paths
from suspension_preview.fmi.native import native_paths
from suspension_preview.fmi.parameters import start_values
from suspension_preview.fmi.plan import connections_by_name
from suspension_preview.fmi.ssp import (COMPONENTS, LOOP_NAME, SystemOptions, loop_of, read_system, ssv_values, write_loop,
                                        write_ssp)
from suspension_preview.commands.run import run_scenario
from suspension_preview.core.scenario import Scenario, flatten, load_scenario, paper_bump

REPO = Path(__file__).resolve().parents[1]
SIGNALS = ("body_acceleration", "suspension_travel", "tire_deflection", "control_force", "control_command",
           "measured_body_acceleration", "preview_measurement", "road_rate", "road_height")


@pytest.fixture(scope="module")
def bump_ssp(fmu_dir, tmp_path_factory):
    """``suspension-preview export --ssp FILE``: the paper's bump test (the default scenario)."""
    path = tmp_path_factory.mktemp("ssp") / f"{LOOP_NAME}.ssp"
    assert main(["export", "--ssp", str(path), "--fmu-dir", str(fmu_dir)]) == 0
    return path


@pytest.fixture(scope="module")
def bump_run(fmu_dir, tmp_path_factory):
    """``run`` on the paper's bump test: its output folder."""
    out = tmp_path_factory.mktemp("run")
    assert run_scenario(paper_bump(), out, fmu_dir).complete
    return out


def assert_same_results(a, b):
    """The result sets in folders ``a`` and ``b`` are the same bit for bit but for their run ids: the CSVs
    byte for byte, ``summary.json`` key for key (its ``files`` checksums included)."""
    for name in ("result.csv", "passive.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    summaries = [json.loads((folder / "summary.json").read_text()) for folder in (a, b)]
    assert summaries[0].pop("run_id") != summaries[1].pop("run_id")
    assert summaries[0] == summaries[1]


def read_rows(path):
    """A result CSV as a header and a float array."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def column(path, name):
    header, rows = read_rows(path)
    return rows[:, header.index(name)]


# --- the file ------------------------------------------------------------------------------------

def test_the_ssp_validates_and_holds_the_loop(bump_ssp, fmu_dir):
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(bump_ssp), validate=True)  # the SSD and every .ssv against the SSP 1.0 schemas
    assert [c.name for c in ssd.system.elements] == ["road_model", "controller_model", "plant_model"]
    models = {COMPONENTS[n]: read_model_description(str(p)) for n, p in fmu_paths(fmu_dir).items()}
    expected = connections_by_name({COMPONENTS[n]: models[COMPONENTS[n]] for n in ("road", "controller", "plant")})
    assert [((c.startElement, c.startConnector), (c.endElement, c.endConnector))
            for c in ssd.system.connections] == expected
    assert len(expected) == 6  # road -> plant (2), road -> controller, controller -> plant, plant -> controller (2)
    with read_system(bump_ssp) as system:
        assert (system.start_time, system.stop_time, system.step_size) == (0.0, 5.0, 0.01)
        for name, component in system.components.items():
            for v in models[name].modelVariables:  # every non-String variable a connector, typed as in the FMU
                if v.type != "String":  # OMSimulator refuses String connectors
                    assert component.connectors[v.name] == (v.causality, v.type, v.unit), (name, v.name)
            assert not [c for c, (_, kind, _) in component.connectors.items() if kind == "String"]
            role = next(r for r, c in COMPONENTS.items() if c == name)
            assert component.parameters == ssv_values(start_values(paper_bump())[role])
            assert component.parameter_sets == ["paper_bump"]
    with zipfile.ZipFile(bump_ssp) as z:
        ssd_text = z.read("SystemStructure.ssd").decode()
    assert '<osp:FixedStepAlgorithm baseStepSize="0.01"' in ssd_text  # libcosim's step size
    assert '<oms:FixedStepMaster description="oms-ma" stepSize="0.01"' in ssd_text  # OMSimulator's
    assert "StepSizeHint" not in ssd_text  # OMSimulator refuses a component's annotations


@pytest.mark.parametrize("name", ["paper_table2.toml", "paper_table3_ignoring.toml", "rough_class_e.toml"])
def test_a_scenario_comes_back_from_its_ssp(fmu_dir, tmp_path, name):
    """The components' parameter values, the default experiment and the annotation give the scenario again."""
    scenario = load_scenario(REPO / "scenarios" / name).replace({"vehicle.rattle_space": 0.1})
    path = write_loop(tmp_path / "loop.ssp", scenario, fmu_paths(fmu_dir))
    with read_system(path) as system:
        loop, back, why = loop_of(system)
    assert why is None
    assert back.name == scenario.name
    assert flatten(back) == flatten(scenario)


def test_proxyfmu_sources_name_the_same_fmus(fmu_dir, tmp_path):
    """``export --proxyfmu`` writes ecos's out-of-process sources; run --system reads the FMUs they name."""
    path = write_loop(tmp_path / "loop.ssp", paper_bump(), fmu_paths(fmu_dir), proxyfmu=True)
    with read_system(path) as system:
        assert system.components["plant_model"].source == ("proxyfmu://localhost?file=resources/"
                                                           "SuspensionPreviewPlant.fmu")
        assert system.fmus["plant_model"].read_bytes() == fmu_paths(fmu_dir)["plant"].read_bytes()
        _, scenario, why = loop_of(system)
    assert why is None and scenario == paper_bump()


def test_the_build_writes_the_loop_with_the_papers_values(fmu_dir, tmp_path, monkeypatch, capsys):
    """``build_fmu.py`` ends by writing the loop beside the FMUs, with the paper's values (named ``paper``).
    The FMUs come from the session's build here: building them again would add nothing."""
    sys.path.insert(0, str(REPO))
    try:
        import build_fmu
    finally:
        sys.path.remove(str(REPO))
    out = tmp_path / "fmu"

    def build_all(folder):
        Path(folder).mkdir()
        return {name: Path(shutil.copy(path, folder)) for name, path in fmu_paths(fmu_dir).items()}

    monkeypatch.setitem(build_fmu.BUILDERS, "python", (build_fmu.BUILDERS["python"][0], build_all))
    assert build_fmu.main(["--out", str(out)]) == 0
    assert f"{out / LOOP_NAME}.ssp  (SSP 1.0, the paper's values)" in capsys.readouterr().out
    with read_system(out / f"{LOOP_NAME}.ssp") as system:
        _, scenario, why = loop_of(system)
    assert why is None and scenario == Scenario()


# --- other masters, from the file alone ----------------------------------------------------------

@pytest.mark.external
def test_libcosim_from_the_ssp_alone_equals_run(bump_ssp, bump_run):
    """libcosim reads the components, connections, parameter sets and step size from the SSP."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(bump_ssp))  # no step size given: the file's
    series = CosimObserver.create_time_series()
    execution.add_observer(series)
    owner = {}
    for component in COMPONENTS.values():
        index = execution.slave_index_from_instance_name(component)
        for v in execution.slave_variables(index):
            name = v.name.decode()
            if name in SIGNALS and v.causality == 2:  # an output
                owner[name] = (index, v.reference)
                assert series.start_time_series(index, v.reference, CosimVariableType.REAL)
    assert sorted(owner) == sorted(SIGNALS)
    steps = 500  # 5 s
    assert execution.step(steps)
    for name in SIGNALS:
        # libcosimpy 0.0.6 drops the last sample of a read that starts at step 0: read from step 1.
        _, numbers, values = series.time_series_real_samples(*owner[name], from_step=1, sample_count=steps)
        numbers, values = np.asarray(numbers), np.asarray(values)
        expected = column(bump_run / "result.csv", name)  # rows t_0 ... t_499
        numbers, values = numbers[numbers < expected.size], values[numbers < expected.size]
        assert numbers.size >= steps - 2
        scale = np.abs(expected).max()
        assert scale > 0
        np.testing.assert_allclose(values, expected[numbers], rtol=0, atol=1e-9 * scale, err_msg=name)


@pytest.mark.external
@pytest.mark.parametrize("proxyfmu", [False, True], ids=["in-process", "proxyfmu"])
def test_ecos_runs_the_ssp(fmu_dir, bump_run, ecos, tmp_path, proxyfmu):
    """ecos's command line runs the SSP, each FMU in its own proxyfmu process or all in its own, exits 0,
    and logs the trajectories of ``run`` (to the six decimals its CSV writer prints)."""
    program, env = ecos
    path = write_loop(tmp_path / "loop.ssp", paper_bump(), fmu_paths(fmu_dir), proxyfmu=proxyfmu)
    done = subprocess.run([str(program), "simulate", "--path", str(path), "--stepSize", "0.01", "--stopTime", "5",
                           "--parameterSet", "paper_bump"], cwd=tmp_path, env={**env, "TMPDIR": str(tmp_path)},
                          capture_output=True, text=True, timeout=300)  # ecos unzips into TMPDIR, and leaves it
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert ("[proxyfmu] Booting FMU instance 'plant_model'" in done.stdout) == proxyfmu
    with open(tmp_path / "loop.csv") as f:
        header = [h.strip() for h in f.readline().split(",")]
    rows = np.loadtxt(tmp_path / "loop.csv", delimiter=",", skiprows=1, usecols=(1, header.index(
        "plant_model::body_acceleration[REAL]"), header.index("controller_model::control_command[REAL]")))
    time, acceleration, command = rows.T
    np.testing.assert_allclose(time, 0.01 * np.arange(501), rtol=0, atol=1e-9)
    for name, values in (("body_acceleration", acceleration), ("control_command", command)):
        expected = column(bump_run / "result.csv", name)
        np.testing.assert_allclose(values, expected, rtol=0, atol=1e-6 * max(1.0, np.abs(expected).max()),
                                   err_msg=name)


# --- run --system --------------------------------------------------------------------------------

def test_run_system_equals_run_bit_for_bit(bump_ssp, bump_run, tmp_path, capsys):
    assert main(["run", "--system", str(bump_ssp), "--out", str(tmp_path)]) == 0
    assert_same_results(tmp_path, bump_run)
    assert capsys.readouterr().out.startswith(f"paper_bump: 500 steps of 0.01 s, results in {tmp_path}")


#: The plant's inputs and outputs under other names, as another tool's plant would have them.
RENAMED = {"control_command": "actuator_force_demand", "road_height": "z_road", "road_rate": "dz_road",
           "body_acceleration": "chassis_acceleration", "measured_suspension_travel": "sensor_travel",
           "measured_body_acceleration": "sensor_acceleration", "suspension_travel": "travel"}


def renamed_plant(fmu, out):
    """A copy of the plant FMU with its variables renamed in modelDescription.xml (pythonfmu maps by value
    reference, so the binary and the script are unchanged)."""
    with zipfile.ZipFile(fmu) as z:
        members = [(info, z.read(info)) for info in z.infolist()]
    with zipfile.ZipFile(out, "w") as z:
        for info, data in members:
            if info.filename == "modelDescription.xml":
                text = data.decode()
                for old, new in RENAMED.items():
                    text, count = re.subn(f'name="{old}"', f'name="{new}"', text)
                    assert count == 1, old
                data = text.encode()
            z.writestr(info, data)
    return out


def test_another_plant_mapped_in_the_ssd_equals_the_core(fmu_dir, tmp_path):
    """The SSD maps the controller and the road onto a plant with other variable names: connections come
    from the file, and the run equals the core's discrete simulation (1e-12 of each signal's scale, as
    the other FMU-against-core tests). It is paced at 4x real time: the summary says so, the rows are the same."""
    sc = paper_bump().replace({"simulation.duration": 2.0})
    paths = fmu_paths(fmu_dir)
    plant = renamed_plant(paths["plant"], tmp_path / "OtherPlant.fmu")
    n = RENAMED
    connections = [(("road", "road_height"), ("plant", n["road_height"])),
                   (("road", "road_rate"), ("plant", n["road_rate"])),
                   (("road", "preview_measurement"), ("controller", "preview_measurement")),
                   (("controller", "control_command"), ("plant", n["control_command"])),
                   (("plant", n["measured_suspension_travel"]), ("controller", "measured_suspension_travel")),
                   (("plant", n["measured_body_acceleration"]), ("controller", "measured_body_acceleration"))]
    parameters = start_values(sc)
    path = write_ssp(tmp_path / "other.ssp", {"road": paths["road"], "controller": paths["controller"], "plant": plant},
                     parameters, SystemOptions("OtherPlantLoop", sc.name, start_time=0.0, stop_time=2.0,
                                               step_size=0.01, connections=connections))
    out = tmp_path / "out"
    assert main(["run", "--system", str(path), "--out", str(out), "--real-time", "4"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.csv", "summary.json"]
    ref = simulate(design(sc), steps=sc.steps + 1)  # the rows include t = duration
    header, _ = read_rows(out / "result.csv")
    assert n["body_acceleration"] in header and "body_acceleration" not in header
    for name in ("body_acceleration", "suspension_travel", "tire_deflection", "control_command", "control_force",
                 "measured_body_acceleration"):  # control_command: the controller's output, under its own name
        values = column(out / "result.csv", name if name == "control_command" else RENAMED.get(name, name))
        scale = np.abs(ref[name][0]).max()
        np.testing.assert_allclose(values, ref[name][0], rtol=0, atol=1e-12 * scale, err_msg=name)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["not_the_loop"] == "its connections are not the loop's equal-name wiring"
    assert "passive.csv" in summary["missing"]
    peak = np.abs(ref["body_acceleration"][0]).max()
    assert summary["signals"][n["body_acceleration"]]["peak"] == pytest.approx(peak, rel=1e-12)
    paced = summary["real_time"]
    assert (paced["factor"], paced["steps"]) == (4.0, sc.steps)
    # The pacing waits for every slot, the last one included, so the run cannot end early; how late it may end
    # depends on the machine's load, which the realtime tier's test judges.
    assert paced["wall_time"] >= 2.0 / 4 * (1 - 1e-3)
    assert set(paced["latency"]) == {"exchange", "road", "controller", "plant", "macro_step"}


def test_a_system_that_fails_part_way_keeps_its_rows(bump_ssp, tmp_path, capsys):
    """A step size the FMUs refuse (0.02 s, not controller.sample_time): not the loop's run, and the FMUs
    discard the first step; the row before it is written, the summary says why, exit 1."""
    path = variant(bump_ssp, tmp_path / "coarse.ssp", ssd=edit('baseStepSize="0.01"', 'baseStepSize="0.02"'))
    out = tmp_path / "out"
    assert main(["run", "--system", str(path), "--out", str(out)]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["not_the_loop"] == "its step size 0.02 s is not controller.sample_time 0.01 s"
    assert not summary["complete"] and summary["completed_steps"] == 1 and "doStep at t=0.0 s" in summary["reason"]
    assert read_rows(out / "result.csv")[1].shape[0] == 1
    assert "summary.json says complete: false" in capsys.readouterr().err


# --- bad files -----------------------------------------------------------------------------------

def variant(source, out, ssd=None, ssv=None, drop=(), raw=None):
    """A copy of the SSP ``source``: its SSD edited by ``ssd(text)``, a component's .ssv by ``ssv = (component,
    edit)``, members dropped; or, with ``raw``, a file of those bytes."""
    if raw is not None:
        out.write_bytes(raw)
        return out
    with zipfile.ZipFile(source) as z:
        contents = {name: z.read(name) for name in z.namelist()}
    if ssd:
        contents["SystemStructure.ssd"] = ssd(contents["SystemStructure.ssd"].decode()).encode()
    if ssv:
        member = f"resources/{ssv[0]}.ssv"
        contents[member] = ssv[1](contents[member].decode()).encode()
    with zipfile.ZipFile(out, "w") as z:
        for name, data in contents.items():
            if name not in drop:
                z.writestr(name, data)
    return out


def edit(old, new):
    """Replace the one ``old`` by ``new``."""
    def apply(text):
        assert text.count(old) == 1, old
        return text.replace(old, new)
    return apply


def retype(name, kind, typed):
    """Give the one connector ``name`` of ``kind`` the type element ``typed``."""
    def apply(text):
        pattern = rf'(<ssd:Connector name="{name}" kind="{kind}"[^>]*>\s*)<ssc:Real[^>]*/>'
        text, count = re.subn(pattern, rf"\g<1>{typed}", text)
        assert count == 1, name
        return text
    return apply


PLANT_COMMAND = ('startElement="controller_model" startConnector="control_command" endElement="plant_model" '
                 'endConnector="control_command"')
BAD = [
    ("not a zip", dict(raw=b"<ssd/>"), r"not an SSP file \(a zip archive"),
    ("no SSD", dict(drop={"SystemStructure.ssd"}), r"no SystemStructure\.ssd"),
    ("malformed SSD", dict(ssd=edit(
        '<ssd:Connector name="road_height" kind="output"', '<ssd:Connector name="road_height"')),
     r"not a valid SSP 1\.0 system structure: .*kind"),
    ("not XML", dict(ssd=lambda t: t[:200]), r"not a valid SSP 1\.0 system structure"),
    ("missing FMU", dict(drop={"resources/SuspensionPreviewPlant.fmu"}),
     r"component plant_model: its FMU resources/SuspensionPreviewPlant\.fmu is not in the archive"),
    ("connector of an unknown variable", dict(ssd=edit(
        'name="road_rate" kind="input"', 'name="road_slope" kind="input"')),
     r"connector plant_model\.road_slope is not a variable of SuspensionPreviewPlant\.fmu"),
    ("connection to an unknown variable", dict(ssd=edit(
        'endElement="plant_model" endConnector="road_rate"', 'endElement="plant_model" endConnector="road_slope"')),
     r"connection road_model\.road_rate -> plant_model\.road_slope: plant_model has no connector 'road_slope' "
     r"\(not a variable"),
    ("connection to an unknown component", dict(ssd=edit(
        'endElement="plant_model" endConnector="road_rate"', 'endElement="car" endConnector="road_rate"')),
     r"connection road_model\.road_rate -> car\.road_rate: there is no component 'car'"),
    ("kind mismatch with the FMU", dict(ssd=edit('name="road_rate" kind="input"', 'name="road_rate" kind="output"')),
     r"connector plant_model\.road_rate is an output in the SSD but an input in SuspensionPreviewPlant\.fmu"),
    ("type mismatch with the FMU", dict(ssd=retype("control_command", "input", "<ssc:Integer />")),
     r"connector plant_model\.control_command is Integer in the SSD but Real in SuspensionPreviewPlant\.fmu"),
    ("type mismatch between ends", dict(ssd=edit(
        PLANT_COMMAND, PLANT_COMMAND.replace('startConnector="control_command"',
                                             'startConnector="dropped_measurements"'))),
     r"connection controller_model\.dropped_measurements -> plant_model\.control_command: type mismatch, Integer "
     r"to Real"),
    ("unit mismatch with the FMU", dict(ssd=retype("road_rate", "input", '<ssc:Real unit="m" />')),
     r"connector plant_model\.road_rate has unit 'm' in the SSD but 'm/s' in SuspensionPreviewPlant\.fmu"),
    ("unit mismatch between ends", dict(ssd=edit(
        'startConnector="road_rate" endElement="plant_model" endConnector="road_rate"',
        'startConnector="road_height" endElement="plant_model" endConnector="road_rate"')),
     r"connection road_model\.road_height -> plant_model\.road_rate: unit mismatch, 'm' to 'm/s'"),
    ("an input fed twice", dict(ssd=edit(
        'startConnector="road_height" endElement="plant_model" endConnector="road_height"',
        'startConnector="road_rate" endElement="plant_model" endConnector="road_rate"')),
     r"input plant_model\.road_rate is fed by two connections"),
    ("algebraic loop", dict(ssd=edit(
        PLANT_COMMAND, PLANT_COMMAND.replace('startElement="controller_model" startConnector="control_command"',
                                             'startElement="plant_model" startConnector="control_force"'))),
     r"algebraic loop: plant_model\.control_force -> plant_model\.control_force"),
    ("parameter of an unknown variable", dict(ssv=("plant_model", edit(
        'name="vehicle.sprung_mass"', 'name="vehicle.sprung_mas"'))),
     r"resources/plant_model\.ssv: parameter 'vehicle\.sprung_mas' is not a variable of SuspensionPreviewPlant\.fmu"),
    ("bad parameter value", dict(ssv=("plant_model", edit(
        '<ssv:Real value="250.0"', '<ssv:Real value="-250.0"'))),
     r"component plant_model: vehicle\.sprung_mass must be >= 10 kg, got -250 kg"),
    ("no stop time", dict(ssd=edit(' stopTime="5.0"', '')),
     r"the DefaultExperiment has no stopTime"),
]


@pytest.mark.parametrize("changes, message", [case[1:] for case in BAD], ids=[case[0] for case in BAD])
def test_a_bad_ssp_is_one_line_and_exit_2(bump_ssp, tmp_path, capsys, changes, message):
    path = variant(bump_ssp, tmp_path / "bad.ssp", **changes)
    out = tmp_path / "out"
    assert main(["run", "--system", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("suspension-preview run: error: bad.ssp: ")
    assert re.search(message, err), err
    assert not out.exists()  # nothing written


def test_the_native_loop_as_an_ssp_equals_run_with_the_native_fmus(native_dir, tmp_path, capsys):
    """``export --fmus native`` puts the native FMUs in the file; ``run --system`` on it writes what
    ``run --fmus native`` writes, bit for bit."""
    path = tmp_path / "loop.ssp"
    assert main(["export", "--ssp", str(path), "--fmus", "native", "--fmu-dir", str(native_dir)]) == 0
    with zipfile.ZipFile(path) as z:
        with z.open(f"resources/{native_paths(native_dir)['controller'].name}") as fmu:
            assert any(n.startswith("sources/") for n in zipfile.ZipFile(fmu).namelist())  # a native FMU
    assert main(["run", "--system", str(path), "--out", str(tmp_path / "system")]) == 0
    assert main(["run", "--fmus", "native", "--fmu-dir", str(native_dir), "--out", str(tmp_path / "run")]) == 0
    assert_same_results(tmp_path / "system", tmp_path / "run")
    capsys.readouterr()


def test_a_scenario_and_a_system_together_are_refused(bump_ssp, capsys):
    path = bump_ssp
    assert main(["run", "--system", str(path), "scenarios/paper_bump.toml"]) == 2
    assert "give a scenario or --system, not both" in capsys.readouterr().err
