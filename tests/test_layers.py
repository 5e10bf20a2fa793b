"""The layers of carsim as contracts: import-linter's, and no private name across modules.

``lint-imports`` (pyproject.toml ``[tool.importlinter]``, run by .ci/run) checks the layers,
the absence of import cycles in carsim.fast and carsim.physics, and that private modules
stay inside their package. It cannot see names: the test below parses every carsim module
and fails on ``from carsim.x import _name`` where ``_name`` is a private name of another
module (a private submodule of the importer's own package is import-linter's business).
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "carsim"

#: Private names imported across modules today, each with the reason it is still allowed;
#: the list only shrinks. (importer, imported module, name)
ALLOWED: dict[tuple[str, str, str], str] = {}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_imports() -> list[tuple[str, str, str, int]]:
    """``(importer, module, name, line)`` of each ``from carsim... import _name`` across modules."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        importer = _module_name(path)
        package = importer if path.name == "__init__.py" else importer.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:  # relative: resolve against the importer's package
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module != "carsim" and not module.startswith("carsim."):
                continue
            for alias in node.names:
                if not _is_private(alias.name) or module == importer:
                    continue
                if (PACKAGE.parent / Path(*module.split("."), alias.name)).is_dir() or (
                        PACKAGE.parent / Path(*module.split("."), alias.name + ".py")).exists():
                    continue  # a private submodule: the private_modules contract checks it
                found.append((importer, module, alias.name, node.lineno))
    return found

@pytest.mark.slow

def test_no_private_name_is_imported_across_modules() -> None:
    offenders = [f"{imp}:{line} imports {name} from {mod}"
                 for imp, mod, name, line in private_imports()
                 if (imp, mod, name) not in ALLOWED]
    assert not offenders, ("private names imported across modules (make them public, or"
                           " move the code): " + "; ".join(offenders))

@pytest.mark.slow

def test_the_allow_list_has_no_stale_entry() -> None:
    current = {(imp, mod, name) for imp, mod, name, _ in private_imports()}
    stale = sorted(set(ALLOWED) - current)
    assert not stale, f"remove from ALLOWED, these imports are gone: {stale}"


def test_the_check_sees_a_private_import() -> None:
    """The parser itself: a private name through an absolute and a relative import."""
    tree = ast.parse("from carsim.fast.loop import _x\nfrom .loop import _y\n")
    names = [a.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
             for a in node.names if _is_private(a.name)]
    assert names == ["_x", "_y"]
    assert not _is_private("__all__") and _is_private("_plant_arrays")


@pytest.mark.slow
def test_import_contracts_are_kept() -> None:
    """``lint-imports`` as CI runs it (skipped where import-linter is not installed)."""
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("import-linter is not installed (pip install -e '.[test]')")
    res = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True,
                         env={"PYTHONPATH": str(ROOT), "PATH": str(Path(exe).parent)})
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
