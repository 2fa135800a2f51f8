"""Build the three FMUs with pythonfmu, complete their modelDescription.xml, and validate them.

pythonfmu 0.7 writes no units, no descriptions, no output dependencies and no InitialUnknowns;
:func:`complete_model_description` adds them from the FMU class's own tables, then every FMU is
checked with ``fmpy.validation.validate_fmu``. The core package is bundled in each FMU's
resources, so an FMU needs only numpy and scipy in the host's Python.

Each FMU bundles the package under a name of its own, ``suspension_preview_<fmu>_<digest>``
(:func:`bundle_name`), and its script imports that name: Python caches modules by name for the
whole process, so under one shared name the first FMU loaded would serve its package to every
later one, whether it was built from other sources or its files were deleted since (fmpy's
``simulate_fmu`` removes an FMU's extracted folder when it is done).
"""

import hashlib
import importlib.util
import os
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from ..common.clib import announced, cache_dir  # noqa: F401 (the FMU builds' cache and announcements)
from ..common.errors import FmuBuildError, FmuFolderError
from .parameters import TWINS, type_definitions

#: FMU name -> (script, class).
FMUS = {
    "controller": ("suspension_preview_controller.py", "SuspensionPreviewController"),
    "plant": ("suspension_preview_plant.py", "SuspensionPreviewPlant"),
    "road": ("suspension_preview_road.py", "SuspensionPreviewRoad"),
}
STAMP = "sources.sha256"

#: Exponents of the SI base units of every unit the FMUs use (FMI 2.0, section 2.2.2).
BASE_UNITS = {
    "s": {"s": 1}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "1": {}, "kg": {"kg": 1}, "N": {"kg": 1, "m": 1, "s": -2}, "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1}, "m3": {"m": 3}, "m2.s": {"m": 2, "s": 1}, "m2/s": {"m": 2, "s": -1},
    "m2/s3": {"m": 2, "s": -3}, "s4/m2": {"m": -2, "s": 4}, "1/m2": {"m": -2},
    "1/N2": {"kg": -2, "m": -2, "s": 4},
}

_ROOT_ORDER = ["ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
               "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure"]


def default_dir():
    """Where the pythonfmu FMUs are built and kept unless a folder is given: ``fmu`` in :func:`cache_dir`."""
    return cache_dir() / "fmu"


def package_dir():
    """The core package folder that is bundled into every FMU."""
    return Path(__file__).resolve().parents[1]


def source_dir():
    """The folder of the FMU scripts: inside the installed package, or ``fmu_src/`` of a checkout."""
    for candidate in (package_dir() / "fmu_src", package_dir().parent / "fmu_src"):
        if all((candidate / script).is_file() for script, _ in FMUS.values()):
            return candidate
    raise FmuBuildError(f"the FMU scripts ({', '.join(s for s, _ in FMUS.values())}) are not next to "
                        f"{package_dir()}")


def sources_digest():
    """SHA-256 over the FMU scripts and the core package: a change means the FMUs are stale."""
    digest = hashlib.sha256()
    files = [source_dir() / script for script, _ in FMUS.values()]
    files += sorted(p for p in package_dir().rglob("*") if p.is_file() and "__pycache__" not in p.parts
                    and p.suffix in (".py", ".json", ".csv", ".toml") and "fmu_src" not in p.parts
                    and p.relative_to(package_dir()).parts[0] != "scenarios")  # installed beside the package
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def fmu_paths(out_dir=None):
    """FMU name -> path of its .fmu file in ``out_dir`` (default :func:`default_dir`)."""
    out_dir = default_dir() if out_dir is None else out_dir
    return {name: Path(out_dir) / f"{cls}.fmu" for name, (_, cls) in FMUS.items()}


def _stamp(out_dir, digest):
    """The stamp of a build: the sources' digest, then the SHA-256 of each FMU file."""
    lines = [digest] + [f"{_file_digest(p)}  {p.name}" for p in fmu_paths(out_dir).values()]
    return "\n".join(lines) + "\n"


def _file_digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _is_current(out_dir, digest):
    """The FMUs in ``out_dir`` were built from these sources and are intact (not truncated, not altered)."""
    stamp = out_dir / STAMP
    try:
        return stamp.read_text() == _stamp(out_dir, digest)
    except OSError:  # a file missing
        return False


def ensure_built(out_dir=None, progress=False):
    """Build the FMUs into ``out_dir`` unless they are there, intact, and their sources have not changed.

    ``out_dir`` defaults to :func:`default_dir`. A stale, missing, truncated or altered FMU is
    rebuilt; ``progress`` says so on stderr (:func:`announced`). Concurrent callers wait for one
    another's build (a lock on ``build.lock`` in ``out_dir``).
    """
    out_dir = default_dir() if out_dir is None else Path(out_dir)
    digest = sources_digest()
    if _is_current(out_dir, digest):
        return fmu_paths(out_dir)
    _make_folder(out_dir)
    with build_lock(out_dir):
        if _is_current(out_dir, digest):  # another process built them while we waited
            return fmu_paths(out_dir)
        with announced("the FMUs", out_dir, "a few seconds", progress):
            return build_all(out_dir)


def _make_folder(out_dir):
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise FmuFolderError(f"the FMU folder {out_dir} is a file; give a folder where the FMUs are built and "
                            f"kept (it is created if missing)") from None
    except OSError as exc:
        raise FmuFolderError(f"cannot make the FMU folder {out_dir}: {exc.strerror or exc}") from None


class build_lock:
    """An exclusive lock on ``out_dir/build.lock`` (waits for another build; none where fcntl is missing)."""

    def __init__(self, out_dir):
        self.path = Path(out_dir) / "build.lock"

    def __enter__(self):
        self.file = open(self.path, "a")
        try:
            import fcntl
        except ImportError:
            return self
        fcntl.flock(self.file.fileno(), fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        self.file.close()


def build_all(out_dir=None):
    """Build, complete and validate the three FMUs into ``out_dir`` (default :func:`default_dir`); returns
    name -> path.

    The FMUs are built in a temporary folder and moved into place only once all three pass
    validation, so a failed build leaves an earlier good one untouched.
    """
    from pythonfmu import FmuBuilder

    out_dir = default_dir() if out_dir is None else Path(out_dir)
    _make_folder(out_dir)
    digest = sources_digest()
    built = {}
    with tempfile.TemporaryDirectory(prefix="suspension_preview_build_") as tmp:
        tmp = Path(tmp)
        for name, (script, cls) in FMUS.items():
            slave = _instantiate(source_dir() / script, cls)
            path, bundle = _bundled_sources(tmp / name, script, bundle_name(name, digest))
            sys.path.insert(0, str(path.parent))  # pythonfmu imports the script, hence its bundle
            try:
                fmu = FmuBuilder.build_FMU(path, dest=tmp / "out", project_files=[bundle],
                                           canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                                           canHandleVariableCommunicationStepSize=False)
            except Exception as exc:  # pythonfmu raises plain exceptions of several kinds
                raise FmuBuildError(f"building {script} failed: {exc}") from exc
            finally:
                sys.path.remove(str(path.parent))
            complete_model_description(fmu, slave)
            problems = _validate(fmu)
            if problems:
                raise FmuBuildError(f"{Path(fmu).name} fails validation: " + "; ".join(problems))
            built[name] = Path(fmu)
        paths = fmu_paths(out_dir)
        for name, fmu in built.items():
            os.replace(fmu, paths[name]) if _same_device(fmu, out_dir) else shutil.move(fmu, paths[name])
    tmp = out_dir / f"{STAMP}.tmp{os.getpid()}"
    tmp.write_text(_stamp(out_dir, digest))
    os.replace(tmp, out_dir / STAMP)
    return paths


def bundle_name(fmu, digest):
    """The package name the FMU ``fmu`` bundles the core under, unique to it and to its sources."""
    return f"suspension_preview_{fmu}_{digest[:16]}"


_IMPORT = re.compile(r"^(from|import) suspension_preview\b(?=[.\s])", re.MULTILINE)


def _bundled_sources(folder, script, name):
    """Copy the package into ``folder/name`` and the script beside it, importing ``name``."""
    bundle = folder / name
    shutil.copytree(package_dir(), bundle,
                    ignore=shutil.ignore_patterns("__pycache__", "fmu_src", "native", "scenarios", "*.pyc"))
    text, imports = _IMPORT.subn(rf"\1 {name}", (source_dir() / script).read_text())
    if not imports:
        raise FmuBuildError(f"{script} does not import suspension_preview at the start of a line")
    path = folder / script
    path.write_text(text)
    return path, bundle


def _same_device(a, b):
    return os.stat(a).st_dev == os.stat(b).st_dev


def _instantiate(script, cls):
    """An instance of the FMU class (as pythonfmu makes at build time), for its variable tables."""
    spec = importlib.util.spec_from_file_location(f"_build_{Path(script).stem}", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        return getattr(module, cls)(instance_name="build")
    finally:
        sys.modules.pop(spec.name, None)


def _validate(fmu):
    from fmpy.validation import validate_fmu

    return [str(p) for p in validate_fmu(str(fmu))]


def complete_model_description(fmu, slave):
    """Rewrite ``modelDescription.xml`` inside ``fmu`` with units, descriptions and structure.

    Every Real gets its unit (declared in ``UnitDefinitions`` with its SI base units), every
    variable its description, ``Outputs`` the declared dependencies (``dependencies=""`` when an
    output depends on no input), ``InitialUnknowns`` the outputs and the calculated parameters,
    and ``DefaultExperiment`` the sample time as step size. Other members are copied unchanged.
    """
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as z:
        infos = z.infolist()
        members = {i.filename: z.read(i) for i in infos}
    members["modelDescription.xml"] = _complete_xml(members["modelDescription.xml"], slave)
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w") as z:
        for info in infos:
            z.writestr(info, members[info.filename], compress_type=info.compress_type)
    os.replace(tmp, fmu)


def _complete_xml(xml, slave):
    root = ET.fromstring(xml)
    variables = root.findall("ModelVariables/ScalarVariable")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    missing = []
    for v in variables:
        name = v.get("name")
        v.set("description", slave.descriptions[name])
        typed = next(child for child in v if child.tag in ("Real", "Integer", "Boolean", "String"))
        if name in TWINS:
            typed.attrib.update(TWINS[name].bounds)
        if typed.tag == "Real":
            unit = slave.units.get(name)
            if not unit:
                missing.append(name)
                continue
            typed.set("unit", unit)
    if missing:
        raise FmuBuildError(f"{slave.modelName}: Reals without a unit: {', '.join(missing)}")
    units = sorted({t.get("unit") for t in root.iter("Real") if t.get("unit")})
    definitions = ET.Element("UnitDefinitions")
    for unit in units:
        element = ET.SubElement(definitions, "Unit", name=unit)
        ET.SubElement(element, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[unit].items()})
    _insert(root, definitions)
    twins = [TWINS[v.get("name")] for v in variables if v.get("name") in TWINS]
    if twins:
        _insert(root, type_definitions(twins))

    experiment = root.find("DefaultExperiment")
    attributes = dict(experiment.attrib) if experiment is not None else {}
    attributes["stepSize"] = repr(float(slave.values["controller.sample_time"]))
    _insert(root, ET.Element("DefaultExperiment", attributes))

    structure = ET.Element("ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for name, _, _ in slave.OUTPUTS:
        deps = " ".join(str(index[d]) for d in sorted(slave.DEPENDENCIES[name], key=index.get))
        ET.SubElement(outputs, "Unknown", index=str(index[name]), dependencies=deps)
    for name in sorted([name for name, _, _ in slave.OUTPUTS + slave.CALCULATED], key=index.get):
        ET.SubElement(initial, "Unknown", index=str(index[name]))
    _insert(root, structure)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _insert(root, element):
    """Put ``element`` where the FMI 2.0 schema's sequence wants it, replacing an old one."""
    old = root.find(element.tag)
    if old is not None:
        root.remove(old)
    rank = _ROOT_ORDER.index(element.tag)
    position = sum(1 for child in root if child.tag in _ROOT_ORDER and _ROOT_ORDER.index(child.tag) < rank)
    root.insert(position, element)
