"""The package's layers, as docs/architecture.md states them: the test reads the page's table of layers and its list
of imports allowed inside functions, parses every module's imports, and fails on an import the page does not
allow, on a cycle between modules, or on a private name taken from another module."""

import ast
import re
from pathlib import Path

import pytest

import suspension_preview

PACKAGE = Path(suspension_preview.__file__).parent
ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.md"
LAYERS_MARK = "<!-- layers: the test reads this table -->"
LAZY_MARK = "<!-- lazy imports: the test reads this list -->"


def stated_layers(text):
    """{layer: set of the layers it may import} from the table after :data:`LAYERS_MARK` in ``text``."""
    rows = text.split(LAYERS_MARK, 1)[1].lstrip().split("\n\n", 1)[0].splitlines()[2:]  # after header and rule
    layers = {}
    for row in rows:
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        layers[cells[0].strip("`")] = set(re.findall(r"`(\w+)`", cells[1]))
    return layers


def stated_lazy_imports(text):
    """(package modules, other modules) that may be imported inside a function, from the list after
    :data:`LAZY_MARK` in ``text``: the first item names the package's modules, the second the others."""
    items = re.split(r"\n- ", text.split(LAZY_MARK, 1)[1].lstrip().split("\n\n", 1)[0].removeprefix("- "))
    package, others = (set(re.findall(r"`([\w.]+)`", re.sub(r"\([^)]*\)", "", item))) for item in items[:2])
    return package, others


LAYERS = stated_layers(ARCHITECTURE.read_text(encoding="utf-8"))
LAZY_PACKAGE, LAZY_OTHERS = stated_lazy_imports(ARCHITECTURE.read_text(encoding="utf-8"))


def module_name(path, package=PACKAGE):
    """``commands.reproduce`` for ``commands/reproduce.py``, ``fmi.ssp`` for ``fmi/ssp/__init__.py``, ``__init__``
    for the package's own ``__init__``."""
    parts = path.relative_to(package).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts) or "__init__"


def modules(package=PACKAGE):
    """{module name: its source} of every module of ``package``."""
    return {module_name(p, package): p.read_text(encoding="utf-8")
            for p in sorted(package.rglob("*.py")) if "__pycache__" not in p.parts}


def imports(name, source, known):
    """``(line, target, at_module_level, names)`` of each import of ``source`` (module ``name``): ``target`` the
    package module imported (a name of ``known``, ``__init__`` for the package itself), else ``None`` and
    ``names`` the outside modules' dotted names."""
    tree = ast.parse(source)
    top = {id(node) for node in tree.body}
    script = set()  # under ``if __name__ == "__main__":``, run as a script only
    for node in tree.body:
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("__name__ == '__main__'", '__name__ == "__main__"'):
            script |= {id(n) for n in ast.walk(node)}
        elif isinstance(node, (ast.If, ast.Try)):
            top |= {id(n) for n in ast.walk(node)}
    is_package = name == "__init__" or any(k.startswith(name + ".") for k in known)
    here = [] if name == "__init__" else name.split(".")
    base_of_level_1 = here if is_package else here[:-1]
    for node in ast.walk(tree):
        at_top = id(node) in top
        if id(node) in script:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "suspension_preview":
                    yield node.lineno, alias.name.removeprefix("suspension_preview").lstrip(".") or "__init__", at_top, ()
                else:
                    yield node.lineno, None, at_top, (alias.name,)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and not (node.module or "").startswith("suspension_preview"):
                yield node.lineno, None, at_top, (node.module,)
                continue
            if node.level == 0:
                base = node.module.split(".")[1:]
            else:
                base = base_of_level_1[:len(base_of_level_1) - (node.level - 1)] + (node.module or "").split(".")
                base = [b for b in base if b]
            for alias in node.names:
                candidate = ".".join([*base, alias.name])
                target = candidate if candidate in known else ".".join(base) or "__init__"
                yield node.lineno, target, at_top, (alias.name,)


def layer_of(module):
    return module.split(".")[0] if module != "__init__" else "__init__"


def layering_errors(sources, layers, lazy_package, lazy_others):
    """Every import of ``sources`` ({module: source}) that ``layers`` and the lazy lists do not allow."""
    known = set(sources)
    errors = []
    for name, source in sources.items():
        layer = layer_of(name)
        if layer not in layers and layer != "__init__":
            errors.append(f"{name}: in no layer of the table")
            continue
        for line, target, at_top, names in imports(name, source, known):
            where = f"{name}:{line}"
            if target is None:
                if not at_top and not any(n == o or n.startswith(o + ".") for n in names for o in lazy_others):
                    errors.append(f"{where}: imports {', '.join(names)} inside a function")
                continue
            if not at_top and name not in lazy_package:
                errors.append(f"{where}: imports {target} inside a function")
            if target == "__init__":
                if set(names) != {"__version__"}:
                    errors.append(f"{where}: takes {', '.join(names)} from the package's __init__")
                continue
            other = layer_of(target)
            if layer != "__init__" and other != layer and other not in layers[layer]:
                errors.append(f"{where}: {layer} imports {target} ({other})")
    return errors


def module_graph(sources):
    """{module: set of the modules it imports at module level}."""
    known = set(sources)
    return {name: {t for _, t, at_top, _ in imports(name, source, known) if at_top and t is not None and t != name}
            for name, source in sources.items()}


def cycles(graph):
    """One cycle (a list of modules, the first repeated at the end) through each strongly connected part."""
    found, state, stack = [], {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                found.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


def private_names_taken(source):
    """``(line, name)`` of each private name (``_x``, not a dunder) ``source`` takes from another module:
    ``from .m import _x``, or ``m._x`` where ``m`` is a name it imports from the package (``from . import archive``)."""
    tree = ast.parse(source)
    imported, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    found.append((node.lineno, a.name))
                imported.add(a.asname or a.name)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in imported
                and node.attr.startswith("_") and not node.attr.startswith("__")):
            found.append((node.lineno, f"{node.value.id}.{node.attr}"))
    return found


def test_the_page_states_seven_layers_each_below_the_next():
    assert list(LAYERS) == ["common", "core", "simulation", "reports", "fmi", "sweeps", "commands"]
    order = list(LAYERS)
    for i, layer in enumerate(order):
        assert LAYERS[layer] <= set(order[:i]), f"{layer} may import a layer listed after it"
    assert LAZY_PACKAGE == {"__init__", "commands.cli"}
    assert {"matplotlib", "pyarrow", "distributed", "fcntl"} <= LAZY_OTHERS


def test_every_module_is_in_a_layer_and_imports_only_what_the_page_allows():
    sources = modules()
    assert len(sources) > 70
    assert {layer_of(m) for m in sources} == set(LAYERS) | {"__init__"}
    assert layering_errors(sources, LAYERS, LAZY_PACKAGE, LAZY_OTHERS) == []


def test_no_cycle_between_modules():
    graph = module_graph(modules())
    assert sum(len(v) for v in graph.values()) > 150  # the walk found the imports
    assert cycles(graph) == []


def test_no_module_takes_another_modules_private_names():
    found = {name: private_names_taken(source) for name, source in modules().items()}
    assert {k: v for k, v in found.items() if v} == {}


# The checks themselves, on small packages written here: each finds what it is for.

TOY_LAYERS = {"low": set(), "high": {"low"}}


def toy(tmp_path, files):
    root = tmp_path / "pkg"
    for rel, text in {"__init__.py": "", "low/__init__.py": "", "high/__init__.py": "", **files}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return modules(root)


def test_an_import_of_a_higher_layer_is_found(tmp_path):
    sources = toy(tmp_path, {"low/a.py": "from ..high.b import f\n", "high/b.py": "from ..low import a\n"})
    assert layering_errors(sources, TOY_LAYERS, set(), set()) == ["low.a:1: low imports high.b (high)"]


def test_an_import_inside_a_function_is_found(tmp_path):
    sources = toy(tmp_path, {"low/a.py": "def f():\n    from . import c\n    import numpy\n", "low/c.py": ""})
    assert layering_errors(sources, TOY_LAYERS, set(), {"scipy"}) == [
        "low.a:2: imports low.c inside a function", "low.a:3: imports numpy inside a function"]
    assert layering_errors(sources, TOY_LAYERS, {"low.a"}, {"numpy"}) == []


def test_a_cycle_is_found(tmp_path):
    sources = toy(tmp_path, {"low/a.py": "from .c import g\n", "low/c.py": "from . import a\n"})
    assert cycles(module_graph(sources)) == [["low.a", "low.c", "low.a"]]


@pytest.mark.parametrize("source, expected", [
    ("from .master import _load\n", [(1, "_load")]),
    ("from . import master\nmaster._function(1)\n", [(2, "master._function")]),
    ("from .master import load\nx._y = 1\n", []),  # x is not a module it imports
])
def test_a_private_name_taken_is_found(source, expected):
    assert private_names_taken(source) == expected
