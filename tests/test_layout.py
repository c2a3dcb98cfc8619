"""The layout shows the layers: every import in src/situated points downward (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import situated

SOURCE = Path(situated.__file__).parent

CORE = "core"
"""The modules directly in ``situated/`` (the generic framework), ``cli.py`` aside."""

#: What each part of the package may import besides itself: the picture in docs/architecture.md.
MAY_IMPORT: dict[str, frozenset[str]] = {
    CORE: frozenset(),
    "rules": frozenset({CORE}),
    "delivery": frozenset({CORE, "rules"}),
    "batch": frozenset({CORE, "delivery"}),
    "gym": frozenset({CORE, "delivery", "batch"}),
    "experiments": frozenset({CORE, "rules", "delivery", "batch"}),
    "sweep": frozenset({CORE, "rules", "delivery", "batch"}),
    "web": frozenset({CORE, "rules", "delivery"}),
    "notebook": frozenset({CORE, "rules", "delivery", "web"}),
    "cli": frozenset({CORE, "rules", "delivery", "batch", "gym", "experiments", "sweep", "web", "notebook"}),
}

#: Modules of a part that other parts may not import: the batched engine's kernel and wall index.
PRIVATE = ("situated.batch._",)


def part_of(module: str, root: Path) -> str:
    """The part a dotted module name under ``situated`` belongs to."""
    parts = module.split(".")
    if len(parts) == 1:
        return CORE
    if (root / parts[1]).is_dir():
        return parts[1]
    return "cli" if parts[1] == "cli" else CORE


def imports_of(path: Path, root: Path) -> list[tuple[int, str]]:
    """Each situated module ``path`` imports (lazy and type-checking imports too), with its line."""
    module = ".".join(path.relative_to(root.parent).with_suffix("").parts)
    package = module.removesuffix(".__init__") if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text("utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            # ``from situated import web`` imports the package ``situated.web``.
            found += [(node.lineno, f"{target}.{alias.name}") for alias in node.names]
    return [(line, name) for line, name in found if name.split(".")[0] == root.name]


def upward_imports(root: Path) -> list[str]:
    """Every import under ``root`` that the layering forbids, as ``file:line: what``."""
    bad: list[str] = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent)
        here = part_of(".".join(rel.with_suffix("").parts).removesuffix(".__init__"), root)
        if here not in MAY_IMPORT:
            bad.append(f"{rel}: part {here!r} has no place in MAY_IMPORT (docs/architecture.md)")
            continue
        for line, name in imports_of(path, root):
            there = part_of(name, root)
            if there != here and there not in MAY_IMPORT[here]:
                bad.append(f"{rel}:{line}: {here} imports {name} ({there})")
            elif there != here and name.startswith(PRIVATE):
                bad.append(f"{rel}:{line}: {here} imports {name}, private to {there}")
    return bad


def test_every_import_points_downward():
    """No module of src/situated imports a part above it, or another part's private module."""
    assert upward_imports(SOURCE) == []


def plant(root: Path, files: dict[str, str]) -> Path:
    """A tree ``situated/`` under ``root``: a folder for each part, and ``files`` (path: source)."""
    for part in MAY_IMPORT.keys() - {CORE, "cli"}:
        (root / "situated" / part).mkdir(parents=True)
    for name, text in files.items():
        path = root / "situated" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "situated"


@pytest.mark.parametrize(
    ("name", "text", "expected"),
    [
        ("world.py", "from situated.delivery import BodyConfig\n", "world.py:1: core imports"),
        ("layer.py", "def f():\n    import situated.web.server\n", "layer.py:2: core imports"),
        ("rules/engine.py", "from situated.delivery.programs import load_shipped\n", "rules imports"),
        ("delivery/top.py", "from situated.cli import main\n", "delivery imports situated.cli"),
        ("delivery/middle.py", "from situated import web\n", "delivery imports situated.web"),
        ("delivery/body.py", "from ..web import session\n", "delivery imports situated.web.session"),
        ("gym/_vector.py", "from situated.batch import _kernel\n", "private to batch"),
        ("batch/_engine.py", "from situated.gym import DeliveryEnv\n", "batch imports"),
        ("robots/arm.py", "from situated import Layer\n", "has no place"),
    ],
)
def test_an_upward_import_is_caught(tmp_path, name, text, expected):
    """A planted upward import (eager, lazy, relative, or of a private module) is reported with its file."""
    root = plant(tmp_path, {"__init__.py": "", name: text})
    bad = upward_imports(root)
    assert len(bad) == 1, bad
    assert expected in bad[0]


def test_downward_imports_pass(tmp_path):
    """Imports the picture allows (robot on core and rules, viewer on robot) are not reported."""
    root = plant(
        tmp_path,
        {
            "__init__.py": "from situated.layer import Layer\n",
            "delivery/top.py": "from situated.rules import Engine\nfrom . import middle\n",
            "web/session.py": "from situated.delivery.scenario import Scenario\n",
            "batch/_engine.py": "from . import _kernel\n",
        },
    )
    assert upward_imports(root) == []


def test_the_architecture_page_names_every_part():
    """docs/architecture.md's picture names each folder of the package."""
    page = (Path(__file__).parents[1] / "docs" / "architecture.md").read_text("utf-8")
    for part in MAY_IMPORT:
        if part not in {CORE, "cli"}:
            assert f"{part}/" in page, part
