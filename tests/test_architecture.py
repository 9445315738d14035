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
