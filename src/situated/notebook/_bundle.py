"""The widget's JavaScript: the viewer's modules and the widget's, joined into one ES module.

anywidget loads a widget's code as one module from a string, where ``import "./view.js"`` has
nothing to resolve against, so the modules are joined here, when the widget is first made, from
the very files ``situated serve`` serves. No bundler: a JavaScript one would be a build step and a
tool outside Python for four small files whose imports are all of one shape, checked here.
"""

from __future__ import annotations

import functools
import re
from importlib import resources

__all__ = ["css", "esm"]

_IMPORT = re.compile(r'^import \{([^}]*)\} from "\./([\w-]+)\.js";$', re.MULTILINE)
_EXPORT = re.compile(r"^export (?:class|function|const|let) (\w+)", re.MULTILINE)
_ANY_IMPORT = re.compile(r"^\s*import\b", re.MULTILINE)


def _source(name: str) -> str:
    if name == "widget":
        return resources.files("situated.notebook").joinpath("widget.js").read_text(encoding="utf-8")
    return resources.files("situated.web").joinpath("static", f"{name}.js").read_text(encoding="utf-8")


def _order(entry: str) -> list[str]:
    """The modules ``entry`` needs, each after the ones it imports."""
    seen: list[str] = []

    def visit(name: str) -> None:
        if name in seen:
            return
        for match in _IMPORT.finditer(_source(name)):
            visit(match[2])
        seen.append(name)

    visit(entry)
    return seen


def _namespace(name: str) -> str:
    return "__situated_" + name.replace("-", "_")


def _module(name: str, *, entry: bool) -> str:
    text = _source(name)
    body = _IMPORT.sub(lambda m: f"const {{{m[1]} }} = {_namespace(m[2])};", text)
    if _ANY_IMPORT.search(body):
        raise ValueError(f"{name}.js: an import the widget's bundle cannot join (only `import {{...}} from`)")
    if entry:
        return body
    exports = _EXPORT.findall(body)
    body = re.sub(r"^export ", "", body, flags=re.MULTILINE)
    # Each module in a scope of its own, as it was: their private names may clash.
    return f"const {_namespace(name)} = (() => {{\n{body}\nreturn {{ {', '.join(exports)} }};\n}})();\n"


@functools.cache
def esm() -> str:
    """The widget's ES module: the viewer's modules, then the widget's, which exports the widget."""
    names = _order("widget")
    return "\n".join(_module(name, entry=name == "widget") for name in names)


@functools.cache
def css() -> str:
    """The viewer's styles, the same file the page loads; every rule is scoped to ``.situated``."""
    return resources.files("situated.web").joinpath("static", "style.css").read_text(encoding="utf-8")
