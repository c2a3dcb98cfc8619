"""Run the package from its sources: import ``situated.x`` from ``x.py`` even where ``x.*.so`` sits beside it.

``pip install -e .`` builds the hot path with mypyc into extension modules next
to their sources, and Python's path finder tries extension suffixes before
``.py``. Deleting or renaming the ``.so`` files would change the installation
for every process; instead, when ``SITUATED_PURE`` is set, ``situated/__init__``
puts this finder first on ``sys.meta_path``. It answers only for the package's
own modules, and only when a ``.py`` file exists for the name, so packages,
data files and everything outside ``situated`` are found as usual. A finder is
the import system's own hook for this (``importlib.abc.MetaPathFinder``);
nothing else is patched.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from types import ModuleType

__all__ = ["SourceFinder", "install", "is_pure"]


def is_pure() -> bool:
    """Whether ``SITUATED_PURE`` asks for the sources (any value but empty or ``0``)."""
    return os.environ.get("SITUATED_PURE", "") not in {"", "0"}


class SourceFinder:
    """Finds a ``situated`` submodule's ``.py`` source before any compiled module of the same name."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        """The source's spec, or ``None`` to let the usual finders answer."""
        del target
        if path is None or not fullname.startswith("situated."):
            return None
        leaf = fullname.rpartition(".")[2]
        for entry in path:
            source = os.path.join(entry, leaf + ".py")  # noqa: PTH118 - import paths are plain strings
            if os.path.isfile(source):  # noqa: PTH113
                return importlib.util.spec_from_file_location(fullname, source)
        return None


def install() -> None:
    """Put a :class:`SourceFinder` first on ``sys.meta_path``, once."""
    if not any(isinstance(f, SourceFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, SourceFinder())
