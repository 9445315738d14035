"""The package's layering: subpackages meet only through each other's public surface."""

import ast
import sys
from pathlib import Path

import skcam

PACKAGE = Path(skcam.__file__).parent


def _imports(path):
    """(line, dotted module, imported names) of every skcam import in ``path``."""
    rel = path.relative_to(PACKAGE)
    here = ["skcam", *rel.parts[:-1]]
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            module = here[: len(here) - node.level + 1] + (node.module or "").split(".")
            module = [m for m in module if m]
        elif node.module and node.module.split(".")[0] == "skcam":
            module = node.module.split(".")
        else:
            continue
        yield node.lineno, module, [alias.name for alias in node.names]


def _private_imports_across_subpackages():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        own = rel.parts[0] if len(rel.parts) > 1 else None
        for line, module, names in _imports(path):
            target = module[1] if len(module) > 1 else None
            if target is None or target == own:
                continue
            private = [n for n in names if n.startswith("_")]
            if any(part.startswith("_") for part in module[2:]) or private:
                found.append(f"{rel}:{line}: from {'.'.join(module)} import {names}")
    return found


def test_no_module_imports_a_private_name_from_another_subpackage():
    assert _private_imports_across_subpackages() == []


def test_the_check_sees_a_private_import(tmp_path, monkeypatch):
    # A control: the same scan flags a module that reaches into another's private module.
    fake = tmp_path / "skcam"
    (fake / "online").mkdir(parents=True)
    (fake / "online" / "_bad.py").write_text(
        "from ..nn._classifier import LSTMClassifier\nfrom ..ensemble import _helper\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    found = _private_imports_across_subpackages()
    assert len(found) == 2 and all("online/_bad.py" in f for f in found)


def _module_imports(package=None):
    """``{module: set of skcam modules it imports}``, function-level imports included."""
    package = PACKAGE if package is None else package
    names = {}
    for path in package.rglob("*.py"):
        parts = ["skcam", *path.relative_to(package).with_suffix("").parts]
        names[path] = parts[:-1] if parts[-1] == "__init__" else parts
    known = {".".join(p) for p in names.values()}
    graph = {}
    for path, parts in names.items():
        here = parts if path.name == "__init__.py" else parts[:-1]
        edges = graph.setdefault(".".join(parts), set())
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                target = here[: len(here) - node.level + 1] + (node.module or "").split(".")
            elif node.module and node.module.split(".")[0] == "skcam":
                target = node.module.split(".")
            else:
                continue
            target = ".".join(t for t in target if t)
            for alias in node.names:  # ``from . import _module`` imports that module
                sub = f"{target}.{alias.name}"
                edges.add(sub if sub in known else target)
    return graph


def _import_cycles(graph):
    """Each module on an import cycle, as the cycle found from it (depth-first)."""
    cycles, done = [], set()

    def visit(module, path):
        if module in path:
            cycles.append(path[path.index(module):] + [module])
            return
        if module in done:
            return
        for target in sorted(graph.get(module, ())):
            if target != module and not module.startswith(target + "."):  # a package's own
                visit(target, path + [module])                             # __init__ chain
        done.add(module)

    for module in sorted(graph):
        visit(module, [])
    return cycles


def test_no_two_modules_import_each_other():
    # nn/_classifier imported _batched inside a method while _batched imported
    # _classifier (issue 29): an import that works only because one side is lazy
    assert _import_cycles(_module_imports()) == []


def test_the_cycle_check_sees_a_lazy_cycle(tmp_path):
    fake = tmp_path / "skcam"
    (fake / "nn").mkdir(parents=True)
    (fake / "nn" / "_a.py").write_text("from ._b import f\n")
    (fake / "nn" / "_b.py").write_text("def f():\n    from ._a import g\n")
    assert _import_cycles(_module_imports(fake)) == [["skcam.nn._a", "skcam.nn._b",
                                                      "skcam.nn._a"]]


def test_subpackages_import_the_factory_from_its_module_not_the_facade():
    # the facade (skcam/__init__) imports every subpackage; a subpackage that imports
    # from it depends on all of them
    facade = set(skcam.__all__) - {"__version__"}
    found = [f"{path.relative_to(PACKAGE)}:{line}: {names}"
             for path in sorted(PACKAGE.rglob("*.py")) if path.parent != PACKAGE
             for line, module, names in _imports(path)
             if module == ["skcam"] and set(names) & facade]
    assert found == []
