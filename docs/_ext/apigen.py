"""Write the API reference (``generated/api_sections.rst``) from the packages' ``__all__``.

Every public subpackage of skcam gets a section: its module docstring, an autosummary
table of its classes and functions (one generated page each, from the docstrings) and
its constants, with the documentation comment found in the module that defines them
(``#:`` comments or a string right after the assignment). New subpackages and names
appear in the reference as soon as they are exported: nothing here lists them by hand.
"""

import importlib
import inspect
import pkgutil
from pathlib import Path

#: Data-flow order of the subpackages (DESIGN.md section 6); others follow alphabetically.
ORDER = ("datasets", "io", "context", "labelling", "preprocessing", "nn", "ensemble",
         "baselines", "model_selection", "metrics", "study", "online", "persistence", "workflow",
         "utils")


def public_subpackages(package="skcam"):
    """Names of the public subpackages/modules of ``package`` that define ``__all__``."""
    root = importlib.import_module(package)
    names = [m.name for m in pkgutil.iter_modules(root.__path__) if not m.name.startswith("_")]
    found = []
    for name in names:
        try:
            module = importlib.import_module(f"{package}.{name}")
        except ImportError:  # an optional dependency is missing: nothing to document
            continue
        if hasattr(module, "__all__"):
            found.append(name)
    rank = {n: i for i, n in enumerate(ORDER)}
    return sorted(found, key=lambda n: (rank.get(n, len(ORDER)), n))


def _defining_module(package_name, name, obj):
    """The submodule of ``package_name`` whose source assigns ``name`` (for data docs)."""
    from sphinx.pycode import ModuleAnalyzer  # Sphinx's own source analyser, as autodoc

    package = importlib.import_module(package_name)
    candidates = [package_name]
    if hasattr(package, "__path__"):
        candidates += [f"{package_name}.{m.name}" for m in pkgutil.iter_modules(package.__path__)]
    for mod_name in candidates:
        try:
            module = importlib.import_module(mod_name)
        except ImportError:
            continue
        if getattr(module, name, None) is obj:
            try:
                docs = ModuleAnalyzer.for_module(mod_name).find_attr_docs()
            except Exception:  # noqa: BLE001 - no source available
                continue
            if ("", name) in docs:
                return mod_name, list(docs[("", name)])
    return None, []


def data_doc(package_name, name):
    """The documentation lines of constant ``name`` exported by ``package_name``."""
    obj = getattr(importlib.import_module(package_name), name)
    return _defining_module(package_name, name, obj)[1]


def classify(package_name):
    """``(classes, functions, data)`` names in ``__all__`` of ``package_name``."""
    module = importlib.import_module(package_name)
    classes, functions, data = [], [], []
    for name in module.__all__:
        obj = getattr(module, name)
        if inspect.isclass(obj):
            classes.append(name)
        elif callable(obj) and (inspect.isfunction(obj) or hasattr(obj, "__wrapped__")):
            functions.append(name)
        else:
            data.append(name)
    return classes, functions, data


def _first_paragraph(doc):
    lines = inspect.cleandoc(doc or "").splitlines()
    out = []
    for line in lines:
        if not line.strip():
            if out:
                break
            continue
        out.append(line)
    return out


_STUB = """{title}
{underline}

.. currentmodule:: {module}

.. {directive}:: {name}
{options}
.. minigallery:: {gallery_names}
   :add-heading: Gallery examples using ``{name}``
   :heading-level: -
"""


def _write_if_changed(path, text):
    path = Path(path)
    if not path.exists() or path.read_text() != text:  # keep Sphinx's cache valid
        path.write_text(text)


def write_stub(folder, module, name, kind):
    """One page per class or function (what autosummary's templates would generate)."""
    options = "   :members:\n   :exclude-members: __init__\n" if kind == "class" else ""
    # sphinx-gallery records a use under the shortest import path (``skcam.X`` for the
    # names the top-level package re-exports): list every path the object has.
    obj = getattr(importlib.import_module(module), name)
    root = importlib.import_module(module.split(".")[0])
    paths = [f"{module}.{name}"]
    if getattr(root, name, None) is obj and root.__name__ != module:
        paths.append(f"{root.__name__}.{name}")
    text = _STUB.format(title=name, underline="=" * len(name), module=module, name=name,
                        directive="autoclass" if kind == "class" else "autofunction",
                        options=options, gallery_names=" ".join(paths))
    path = Path(folder) / f"{module}.{name}.rst"
    _write_if_changed(path, text)
    return path


def write_api(out_path, package="skcam"):
    folder = Path(out_path).parent
    folder.mkdir(parents=True, exist_ok=True)
    stubs = set()
    lines = []
    root = importlib.import_module(package)
    # Names the top-level package defines itself (in a private top-level module such as
    # skcam._factory), not re-exports of a subpackage's: the factory.
    own = [n for n in root.__all__ if callable(getattr(root, n))
           and getattr(getattr(root, n), "__module__", "").startswith(f"{package}._")]
    if own:
        title = f":mod:`{package}`"
        lines += [f".. _api_{package}:", "", title, "-" * len(title), "",
                  f".. currentmodule:: {package}", "", ".. rubric:: Functions", "",
                  ".. autosummary::", "   :toctree: generated/", "   :nosignatures:", ""]
        lines += [f"   {name}" for name in own] + ["", ""]
        stubs.update(write_stub(folder, package, name, "function") for name in own)
    for sub in public_subpackages(package):
        full = f"{package}.{sub}"
        module = importlib.import_module(full)
        title = f":mod:`{full}`"
        lines += [f".. _api_{sub}:", "", title, "-" * len(title), "",
                  f".. automodule:: {full}", "   :no-members:", "   :no-index:", "",
                  f".. currentmodule:: {full}", ""]
        classes, functions, data = classify(full)
        for heading, names in (("Classes", classes), ("Functions", functions)):
            if not names:
                continue
            lines += [f".. rubric:: {heading}", "", ".. autosummary::", "   :toctree: generated/",
                      "   :nosignatures:", ""]
            lines += [f"   {name}" for name in names]
            for name in names:
                stubs.add(write_stub(folder, full, name,
                                     "class" if heading == "Classes" else "function"))
            lines.append("")
        if data:
            lines += [".. rubric:: Constants", ""]
            for name in data:
                value = getattr(module, name)
                doc = data_doc(full, name)
                lines += [f".. data:: {name}", ""]
                lines += [f"   {line}" if line.strip() else "" for line in doc or
                          ["(undocumented)"]]
                text = repr(value)
                if len(text) <= 600 and "\n" not in text and " object at 0x" not in text:
                    lines += ["", "   Value::", "", f"      {text}"]
                lines.append("")
        lines.append("")
    for old in folder.glob(f"{package}.*.rst"):  # names no longer exported
        if old not in stubs:
            old.unlink()
    text = "\n".join(lines)
    _write_if_changed(out_path, text)
    return text
