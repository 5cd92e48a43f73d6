"""The package layout: which package may import which, and how long a function may be.

The library is layered (see ``sphcourse/__init__.py`` and the book's Architecture
page); a module may import its own package and the packages below it, never one
above. The rule is checked on the source (every ``import``, also those inside
functions), so a lazy import cannot hide a wrong dependency.
"""
from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "sphcourse"

#: layer of each top-level part of the package, lowest first
LAYERS = {"constants": 0, "exact": 1, "solver": 2, "io": 3, "scenes": 4, "course": 5, "__main__": 6}
#: the longest a function may be (lines from ``def`` to its last line, docstring included)
MAX_FUNCTION_LINES = 80


def _part(module: str) -> str | None:
    """``sphcourse.solver.engine`` -> ``solver``; None for the package root itself."""
    parts = module.split(".")
    if parts[0] != "sphcourse" or len(parts) == 1:
        return None
    return parts[1]


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path):
    """(line, imported module) for every import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = _module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield node.lineno, mod
            if mod == "sphcourse":          # from sphcourse import solver, course, ...
                for alias in node.names:
                    yield node.lineno, f"sphcourse.{alias.name}"


def _library_files():
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_module_belongs_to_a_layer():
    unknown = {str(p.relative_to(ROOT)) for p in _library_files()
               if _part(_module_name(p)) is not None and _part(_module_name(p)) not in LAYERS}
    assert not unknown, f"modules outside the layered packages: {sorted(unknown)}"


def test_no_package_imports_a_higher_one():
    wrong = []
    for path in _library_files():
        own = _part(_module_name(path))
        if own is None:
            continue
        for line, mod in _imports(path):
            other = _part(mod) if mod.startswith("sphcourse") else None
            if other in LAYERS and LAYERS[other] > LAYERS[own]:
                wrong.append(f"{path.relative_to(ROOT)}:{line} ({own}) imports {mod} ({other})")
    assert not wrong, "lower packages import higher ones:\n" + "\n".join(wrong)


def test_the_layer_check_catches_a_wrong_import(tmp_path, monkeypatch):
    """The check itself: a solver module importing the course tools is reported."""
    fake = tmp_path / "sphcourse" / "solver" / "bad.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("def f():\n"
                    "    from sphcourse.course.analysis import l1_errors\n"
                    "    from ..scenes import SCENES\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    found = [mod for _, mod in _imports(fake)]
    assert found == ["sphcourse.course.analysis", "sphcourse.scenes"]
    assert all(LAYERS[_part(m)] > LAYERS["solver"] for m in found)


def test_exact_solutions_import_nothing_of_the_solver():
    for path in sorted((PKG / "exact").rglob("*.py")):
        for line, mod in _imports(path):
            assert not mod.startswith("sphcourse.") or _part(mod) in ("constants", "exact"), \
                f"{path.relative_to(ROOT)}:{line} imports {mod}"


def test_importing_the_solver_loads_nothing_above_it():
    code = ("import sys, sphcourse.solver.engine, sphcourse.solver.gravity;"
            "print([m for m in sys.modules if m.startswith(('sphcourse.course', 'sphcourse.scenes',"
            " 'sphcourse.io'))])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _functions(paths):
    for path in paths:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                start = node.decorator_list[0].lineno if node.decorator_list else node.lineno
                yield node.end_lineno - start + 1, f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"


def test_no_function_is_longer_than_the_limit():
    paths = _library_files() + sorted((ROOT / "benchmarks").glob("*.py"))
    long = sorted(((n, where) for n, where in _functions(paths) if n > MAX_FUNCTION_LINES), reverse=True)
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: " + "; ".join(f"{w} ({n})" for n, w in long)


_PRIVATE = re.compile(r"from\s+sphcourse[\w.]*\s+import\s+\(?([^)\n]*)")


def test_no_notebook_imports_a_private_name():
    bad = []
    for nb_path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        nb = json.loads(nb_path.read_text(encoding="utf-8"))
        for i, cell in enumerate(nb["cells"]):
            if cell["cell_type"] != "code":
                continue
            src = "".join(cell["source"])
            for m in _PRIVATE.finditer(src):
                names = [n.strip().split(" as ")[0] for n in m.group(1).split(",")]
                bad += [f"{nb_path.name} cell {i}: {n}" for n in names if n.startswith("_")]
            bad += [f"{nb_path.name} cell {i}: {m.group(0)}"
                    for m in re.finditer(r"\bsphcourse(?:\.\w+)*\._\w+", src)]
    assert not bad, "notebooks use private names: " + "; ".join(bad)


@pytest.mark.parametrize("package", ["solver", "exact", "io", "scenes", "course"])
def test_each_package_says_what_it_holds_and_may_import(package):
    doc = ast.get_docstring(ast.parse((PKG / package / "__init__.py").read_text(encoding="utf-8")))
    assert doc and "import" in doc.lower(), f"sphcourse/{package}/__init__.py must state its imports"
