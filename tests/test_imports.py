"""Imports point one way (`sim <- agent <- lab <- {backend, live} <- cli`, import-linter's
contracts in pyproject.toml) and every import is one import-linter can see: no module of the
project loads a module of the project through `importlib` or `__import__`."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PACKAGES: tuple[str, ...] = tuple(PYPROJECT["tool"]["importlinter"]["root_packages"])
DYNAMIC = {"import_module", "__import__", "find_spec", "spec_from_file_location"}
"""`importlib.import_module`, `__import__` (builtin or importlib's), `importlib.util.find_spec`
and loading a module from a file path."""
SOURCES = [*PACKAGES, "tests", "scripts", "examples"]


def _name(call: ast.Call) -> str | None:
    f = call.func
    return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None


def back_doors(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, what) of every dynamic import of a project module, or of a module named by an
    expression (which may be one)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and _name(node) in DYNAMIC:
            arg = node.args[0] if node.args else None
            target = arg.value if isinstance(arg, ast.Constant) else None
            if not isinstance(target, str):
                found.append((node.lineno, f"{_name(node)}(<expression>)"))
            elif target.split(".")[0] in PACKAGES or target.endswith(".py"):
                found.append((node.lineno, f"{_name(node)}({target!r})"))
    return found


def test_the_check_sees_a_back_door() -> None:
    source = "import importlib\nm = importlib.import_module('backend.cli')\n__import__('json')\n"
    assert back_doors(ast.parse(source)) == [(2, "import_module('backend.cli')")]


def test_no_dynamic_import_of_a_project_module() -> None:
    found = [
        f"{path.relative_to(ROOT)}:{line}: {what}"
        for top in SOURCES
        for path in sorted((ROOT / top).rglob("*.py"))
        for line, what in back_doors(ast.parse(path.read_text(encoding="utf-8")))
        if path != Path(__file__).resolve()
    ]
    assert found == []


def test_the_layers_contract_names_every_package() -> None:
    contracts = PYPROJECT["tool"]["importlinter"]["contracts"]
    layers = next(c["layers"] for c in contracts if c["type"] == "layers")
    assert layers == ["cli", "backend | live", "lab", "agent", "sim"]
    assert {p.strip() for layer in layers for p in layer.split("|")} == set(PACKAGES)
