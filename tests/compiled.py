"""The modules pyproject.toml has mypyc compile, read from its build configuration."""

from __future__ import annotations

import tomllib
from pathlib import Path

_PYPROJECT = Path(__file__).parent.parent / "pyproject.toml"
_BUILD = tomllib.loads(_PYPROJECT.read_text())["tool"]["hatch"]["build"]
_INCLUDE: list[str] = _BUILD["targets"]["wheel"]["hooks"]["mypyc"]["include"]

#: Dotted names, such as ``situated.runner``.
COMPILED_MODULES = tuple(p.removeprefix("/src/").removesuffix(".py").replace("/", ".") for p in _INCLUDE)
