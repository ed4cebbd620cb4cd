"""The layout of the hrc_cpp package: folders by role, and the rule for imports inside
functions (CONTRIBUTING.md, docs/typing.md)."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import re
from pathlib import Path

import hrc_cpp
import pytest
from conftest import REPO

SOURCE = REPO / "python" / "hrc_cpp"
INSTALLED = Path(hrc_cpp.__file__).parent
#: Files that may stay at the top: the package itself, the private repr helper, the typing marker.
TOP_FILES = {"__init__.py", "_repr.py", "py.typed"}
#: What the build adds beside the sources: the C++ module and its stubs, the lcm-gen message
#: types (Python and Java) and the runtime binary.
BUILT = {"_core", "msg", "java", "bin", "__pycache__"}
ROLES = {"recordings", "fitting", "bundle", "runs", "analysis", "cli"}


def _stray_entries(top: Path) -> list[str]:
    """Entries of ``top`` that are neither an allowed file, a build product nor a subpackage."""
    stray = []
    for p in sorted(top.iterdir()):
        if p.name in TOP_FILES or p.name in BUILT or re.fullmatch(r"_core\..*\.so", p.name):
            continue
        if not (p.is_dir() and (p / "__init__.py").is_file()):
            stray.append(p.name)
    return stray


@pytest.mark.parametrize("top", [SOURCE, INSTALLED], ids=["source", "installed"])
def test_the_top_level_holds_only_subpackages(top):
    assert top.is_dir()
    assert _stray_entries(top) == [], f"{top}: move these modules into a role subpackage"


def test_the_check_finds_a_flat_module(tmp_path):
    (tmp_path / "__init__.py").touch()
    (tmp_path / "fit.py").touch()
    (tmp_path / "fitting").mkdir()
    (tmp_path / "fitting" / "__init__.py").touch()
    (tmp_path / "notes").mkdir()  # a folder that is not a package
    assert _stray_entries(tmp_path) == ["fit.py", "notes"]


def test_every_role_has_a_subpackage_that_says_what_goes_in_it():
    for p in sorted(SOURCE.iterdir()):
        if p.is_dir() and p.name not in BUILT:
            doc = ast.get_docstring(ast.parse((p / "__init__.py").read_text()))
            assert doc, f"{p.name}/__init__.py needs a docstring saying what goes there"
    assert ROLES <= {p.name for p in SOURCE.iterdir() if (p / "__init__.py").is_file()}


def test_every_public_module_imports():
    def fail(name: str) -> None:
        raise ImportError(f"walking {name} failed")

    names = [
        m.name
        for m in pkgutil.walk_packages(hrc_cpp.__path__, "hrc_cpp.", onerror=fail)
        if not any(part.startswith("_") for part in m.name.split("."))
    ]
    for name in names:
        importlib.import_module(name)
    moved = {
        "hrc_cpp.recordings.io",
        "hrc_cpp.recordings.lcmlog",
        "hrc_cpp.recordings.register",
        "hrc_cpp.fitting.fit",
        "hrc_cpp.fitting.hmm",
        "hrc_cpp.fitting.evaluate",
        "hrc_cpp.bundle.model",
        "hrc_cpp.runs.config",
        "hrc_cpp.runs.profiles",
        "hrc_cpp.runs.study",
        "hrc_cpp.runs.hub",
        "hrc_cpp.analysis.logs",
        "hrc_cpp.analysis.timeline",
        "hrc_cpp.analysis.plots",
        "hrc_cpp.cli.main",
        "hrc_cpp.cli.cell",
        "hrc_cpp.cli.model",
        "hrc_cpp.cli.progress",
    }
    assert moved <= set(names)


def _unmarked_lazy_imports(path: Path) -> list[str]:
    """``file:line`` of each import inside a function with no ``# Lazy:`` comment on its line
    or between the function's first line and it."""
    lines = path.read_text().splitlines()
    found: set[int] = set()
    for fn in ast.walk(ast.parse("\n".join(lines))):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Import | ast.ImportFrom):
                said = lines[fn.lineno - 1 : node.end_lineno]
                if not any("# Lazy:" in line or "(Lazy:" in line for line in said):
                    found.add(node.lineno)
    return [f"{path.name}:{n}" for n in sorted(found)]


def test_imports_inside_functions_say_why():
    unmarked = [
        f"{p.relative_to(SOURCE)}: {where}"
        for p in sorted(SOURCE.rglob("*.py"))
        for where in _unmarked_lazy_imports(p)
    ]
    assert unmarked == [], "import at the top, or say with `# Lazy:` which cycle or slow library"


def test_the_lazy_check_finds_an_unmarked_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text(
        "def a():\n    # Lazy: slow\n    import json\n\n"
        "def b():\n    import json  # lazy: wrong case\n\n"
        "def c():\n    x = 1\n    from os import path\n"
    )
    assert _unmarked_lazy_imports(f) == ["m.py:6", "m.py:10"]
