"""The layout's rules, enforced (issue 14).

* The library never loads a script by path; ``proofs/`` and ``analysis/`` are thin
  entry points over library modules, and the wheel carries no copy of them.
* ``core`` imports no back end; ``symbolic`` imports SymPy and no numeric back end;
  ``numeric`` does not import SymPy at import time. Each module is imported in a
  fresh interpreter, so that nothing another test imported can hide a violation.
* The command starts without SymPy, NumPy or CasADi: a verb's modules are imported
  only when that verb runs.
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "src" / "sourceseek"

NUMERIC_BACKENDS = ("numpy", "scipy", "casadi", "control", "matplotlib")


def modules_of(package: str) -> list[str]:
    base = PKG / package
    names = []
    for f in sorted(base.rglob("*.py")):
        rel = f.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names.append(".".join(parts))
    return names


def imported_after(modules: list[str]) -> dict[str, list[str]]:
    """For each module: the top-level packages in sys.modules after importing it alone."""
    probe = ("import importlib, json, sys; importlib.import_module(sys.argv[1]); "
             "print(json.dumps(sorted({k.split('.')[0] for k in sys.modules})))")
    out = {}
    for m in modules:
        r = subprocess.run([sys.executable, "-c", probe, m], capture_output=True, text=True,
                           timeout=120)
        assert r.returncode == 0, (m, r.stderr[-2000:])
        out[m] = json.loads(r.stdout)
    return out


def test_no_script_loading_in_the_library():
    needles = ("load_script", "spec_from_file_location", "run_path", "sys.path.insert",
               "sys.path.append")
    found = [(f.relative_to(ROOT), n) for f in PKG.rglob("*.py") for n in needles
             if n in f.read_text()]
    assert found == []


def test_wheel_carries_no_scripts():
    text = (ROOT / "pyproject.toml").read_text()
    assert "force-include" not in text
    assert 'packages = ["src/sourceseek"]' in text


@pytest.mark.parametrize("folder", ["proofs", "analysis"])
def test_entry_points_are_thin(folder):
    for f in sorted((ROOT / folder).glob("*.py")):
        tree = ast.parse(f.read_text())
        defs = [n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))]
        assert defs == [], f"{f.name} defines {[d.name for d in defs]}: put them in the library"
        imports = [n for n in tree.body if isinstance(n, ast.ImportFrom)]
        assert any(n.module and n.module.startswith("sourceseek.") for n in imports), f.name
        assert len(f.read_text().splitlines()) <= 20, f"{f.name} is more than a few lines"


def test_core_imports_no_back_end():
    for m, mods in imported_after(modules_of("core")).items():
        bad = [b for b in ("sympy", *NUMERIC_BACKENDS) if b in mods]
        assert bad == [], f"{m} imports {bad}"


def test_symbolic_imports_no_numeric_back_end():
    for m, mods in imported_after(modules_of("symbolic")).items():
        bad = [b for b in NUMERIC_BACKENDS if b in mods]
        assert bad == [], f"{m} imports {bad}"


def test_numeric_does_not_import_sympy():
    for m, mods in imported_after(modules_of("numeric")).items():
        assert "sympy" not in mods, f"{m} imports sympy"


def test_the_command_starts_without_the_heavy_libraries():
    code = ("import sys\nfrom sourceseek.cli import main\n"
            "try:\n    main(['--version'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(k for k in ('sympy', 'numpy', 'casadi', 'control', 'scipy', "
            "'matplotlib') if k in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_every_verb_module_imports_lightly():
    from sourceseek import cli

    names = [m for m in modules_of("cli") if not m.endswith("__main__")]
    for m, mods in imported_after(names).items():
        bad = [b for b in ("sympy", "numpy", "casadi", "control", "scipy") if b in mods]
        assert bad == [], f"{m} imports {bad} at import time"
    assert cli.build_parser() is not None  # the full parser still builds every verb


def test_public_api_resolves():
    import sourceseek

    for name in sourceseek.__all__:
        assert getattr(sourceseek, name) is not None, name
    with pytest.raises(AttributeError):
        sourceseek.no_such_name  # noqa: B018


def test_readme_examples_run_as_doctests():
    import doctest

    res = doctest.testfile(str(ROOT / "README.md"), module_relative=False,
                           optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.attempted >= 5 and res.failed == 0, res


def test_package_docstring_examples_run():
    import doctest

    import sourceseek

    res = doctest.testmod(sourceseek, optionflags=doctest.ELLIPSIS)
    assert res.attempted >= 1 and res.failed == 0, res


def test_architecture_map_is_in_the_repository():
    text = (ROOT / "ARCHITECTURE.md").read_text()
    for pkg in ("core", "symbolic", "codegen", "numeric", "studies", "proofs", "report", "cli"):
        assert (PKG / pkg / "__init__.py").is_file(), pkg
        assert f"{pkg}/" in text, pkg
    readme = (ROOT / "README.md").read_text()
    assert "ARCHITECTURE.md" in readme and "../shared" not in readme
