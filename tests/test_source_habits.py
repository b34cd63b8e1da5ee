"""Habits of the source tree, checked by scanning it: no cross-package private imports; no
citation of a document the repository does not hold and no vague name for the machine."""

from __future__ import annotations

import ast
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Top-level folders whose Python files are scanned.
SOURCE_DIRS = ("cdplan", "exporters", "tools", "examples", "tests")
#: Text the repository's code and docs must not contain (case-insensitive), with the reason. Split
#: so that this file does not contain them itself.
FORBIDDEN_TEXT = {
    "DESIGN" + ".md": "a design-notes file outside the repository: cite the docs/ page instead",
    "this " + "box": "vague: name the machine (e.g. 'the shared 2-core test machine')",
}
#: Folders never scanned for text: environments, caches, run outputs.
SKIPPED_DIRS = {
    ".git",
    ".venv",
    ".venv-base",
    "runs",
    "__pycache__",
    ".pytest_cache",
    ".ruff_cache",
}
#: Text files scanned: code, docs, configuration (and .ci/run, which has no suffix).
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".cfg", ".ini", ".yml", ".yaml", ".sh", ".cpp"}
#: The project's import packages: private imports from elsewhere (argparse's) are not checked.
PACKAGES = ("cdplan", "exporters")


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _package_of(path: Path) -> str:
    """Dotted package that ``path`` (a .py file under ROOT) belongs to, e.g. ``cdplan.cli``.

    A test file belongs to the package it tests, named by its folder: ``tests/bridges/mavlink``
    tests ``cdplan.bridges.mavlink``, ``tests/exporters`` tests ``exporters``, ``tests/`` itself
    tests ``cdplan``.
    """
    rel = path.relative_to(ROOT)
    if rel.parts[0] == "tests":
        folders = rel.parts[1:-1]
        if folders[:1] == ("exporters",):
            return "exporters"
        return ".".join(("cdplan", *folders))
    folders = rel.parts[:-1]
    return ".".join(folders)


def _imported_names(tree: ast.AST, package: str) -> list[tuple[int, str]]:
    """(line, absolute dotted name) of everything the module imports; relative imports resolved."""
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join([*parts, *([node.module] if node.module else [])])
            else:
                base = node.module or ""
            names += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return names


def cross_package_private_imports(path: Path) -> list[str]:
    """``file:line: name`` for each import in ``path`` that reaches into another package's private
    module or name.

    A private name ``P._x`` (``_x`` a module or an attribute) may be imported from package ``P``
    itself and from its subpackages (``cdplan._version`` is shared by all of ``cdplan``), nowhere
    else: other packages use what ``P/__init__.py`` exports.
    """
    package = _package_of(path)
    found = []
    for line, name in _imported_names(ast.parse(path.read_text(encoding="utf-8")), package):
        parts = name.split(".")
        private = next((i for i, p in enumerate(parts) if _is_private(p)), None)
        if private is None:
            continue
        if parts[0] not in PACKAGES:
            continue
        owner = ".".join(parts[:private])
        if (ROOT / Path(*parts[:private])).with_suffix(".py").is_file():
            owner = owner.rpartition(".")[0]  # ``_x`` is a name in module ``owner``
        if package != owner and not package.startswith(owner + "."):
            found.append(f"{path.relative_to(ROOT)}:{line}: {name}")
    return found


def _python_files() -> list[Path]:
    return sorted(p for d in SOURCE_DIRS for p in (ROOT / d).rglob("*.py"))


def test_no_module_imports_another_packages_private_names():
    found = [hit for p in _python_files() for hit in cross_package_private_imports(p)]
    assert found == [], "import these from the package's __init__ instead:\n" + "\n".join(found)


def test_the_scan_sees_a_cross_package_private_import(tmp_path, monkeypatch):
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path)
    cli = tmp_path / "cdplan" / "cli"
    cli.mkdir(parents=True)
    (cli / "_x.py").write_text(
        "from cdplan.viz._app import ViewerApp\n"  # another package's private module: flagged
        "from .._version import __version__\n"  # an ancestor's private module: allowed
        "from ._checks import check\n"  # its own package's: allowed
        "from ..sim import _cases\n"  # a sibling's private module, relative: flagged
        "import exporters._pipeline\n"  # flagged
        "from cdplan.train.trainer import _Run\n"  # a private name of another package: flagged
        "from argparse import _SubParsersAction\n"  # not the project's: not checked
    )
    (tmp_path / "cdplan" / "train").mkdir()
    (tmp_path / "cdplan" / "train" / "trainer.py").write_text("")
    tests = tmp_path / "tests" / "sim"
    tests.mkdir(parents=True)
    (tests / "test_y.py").write_text(
        "from cdplan.sim._crowd import Crowd\n"  # the tested package's: allowed
        "from cdplan.runtime._actions import N_SPEEDS\n"  # flagged
        "from cdplan.sim.env import _helper\n"  # a private name of the tested package: allowed
    )
    (tmp_path / "cdplan" / "sim").mkdir()
    (tmp_path / "cdplan" / "sim" / "env.py").write_text("")
    assert cross_package_private_imports(cli / "_x.py") == [
        "cdplan/cli/_x.py:1: cdplan.viz._app.ViewerApp",
        "cdplan/cli/_x.py:4: cdplan.sim._cases",
        "cdplan/cli/_x.py:5: exporters._pipeline",
        "cdplan/cli/_x.py:6: cdplan.train.trainer._Run",
    ]
    assert cross_package_private_imports(tests / "test_y.py") == [
        "tests/sim/test_y.py:2: cdplan.runtime._actions.N_SPEEDS"
    ]


def _text_files(root: Path) -> list[Path]:
    files = []
    for folder, dirs, names in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d not in SKIPPED_DIRS)  # never walk into a venv
        here = Path(folder)
        in_ci = here.relative_to(root).parts[:1] == (".ci",)
        files += [here / n for n in sorted(names) if in_ci or Path(n).suffix in TEXT_SUFFIXES]
    return files


def forbidden_text(root: Path) -> list[str]:
    """``file:line: text (reason)`` for each occurrence of a :data:`FORBIDDEN_TEXT` entry."""
    found = []
    for path in _text_files(root):
        lines = path.read_text(encoding="utf-8", errors="replace").lower().splitlines()
        for number, line in enumerate(lines, 1):
            for text, reason in FORBIDDEN_TEXT.items():
                if text.lower() in line:
                    found.append(f"{path.relative_to(root)}:{number}: {text} ({reason})")
    return found


def test_no_citation_of_outside_documents_and_no_vague_machine():
    found = forbidden_text(ROOT)
    assert found == [], "\n".join(found)


def test_the_text_scan_sees_code_docs_and_ci(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("fine\nsee " + "DESIGN" + ".md section 3\n")
    (tmp_path / ".ci").mkdir()
    (tmp_path / ".ci" / "run").write_text("# on This " + "Box\n")
    (tmp_path / ".venv").mkdir()
    (tmp_path / ".venv" / "x.py").write_text("this " + "box\n")  # skipped
    design, box = FORBIDDEN_TEXT
    assert forbidden_text(tmp_path) == [
        f".ci/run:1: {box} ({FORBIDDEN_TEXT[box]})",
        f"docs/a.md:2: {design} ({FORBIDDEN_TEXT[design]})",
    ]
