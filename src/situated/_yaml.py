"""Reading YAML input: PyYAML's safe loader, refusing duplicate keys and bounding the work a file may ask for.

PyYAML composes a whole document into nodes (about a kilobyte each, with their
marks) before it builds any value, and it expands aliases only when the values
are used: 17 KB of YAML can stand for a million values. So the values are built
here straight from the parser's events, each one counted with the size of the
aliases it repeats, and the count is checked as it grows: memory stays in
proportion to the values, and a file that stands for too many is refused at the
line where it goes over. Scalars are still resolved and constructed by
PyYAML's own resolver and safe constructors.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Final

import yaml
from yaml import events, nodes

from situated.errors import SituatedError

__all__ = ["MAX_DEPTH", "MAX_VALUES", "load_yaml"]

#: The most values (scalars, lists and mappings) a file may stand for, each alias counted as what it repeats.
MAX_VALUES: Final = 2_000_000
#: The deepest nesting of lists and mappings a file may have.
MAX_DEPTH: Final = 64

_Base: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser when PyYAML was built with it
_SEQ: Final = "tag:yaml.org,2002:seq"
_MAP: Final = "tag:yaml.org,2002:map"
_MERGE: Final = "tag:yaml.org,2002:merge"
_COLLECTION_TAGS: Final = frozenset({_SEQ, _MAP, "tag:yaml.org,2002:set", "tag:yaml.org,2002:omap"})
_DECIMAL_INT: Final = re.compile(r"[-+]?(?:0|[1-9][0-9]*)")
_DECIMAL_FLOAT: Final = re.compile(r"[-+]?[0-9]+\.[0-9]*")


class _MergeKey:
    """The ``<<`` key of a mapping: the mappings after it are merged in."""


_MERGE_KEY: Final = _MergeKey()


@dataclass
class _Open:
    """A list or mapping whose end event has not come yet."""

    mapping: bool
    anchor: str | None
    weight: int = 1
    items: list[Any] = field(default_factory=list)
    keys: dict[Any, int] = field(default_factory=dict)  # key -> its line, to report a repeat
    merged: list[dict[Any, Any]] = field(default_factory=list)
    key: Any = None
    has_key: bool = False


class _Loader(_Base):  # type: ignore[misc]  # PyYAML's loaders are untyped
    """PyYAML's safe loader, building values from its events (see the module's docstring)."""

    def __init__(self, text: str, source: str, max_values: int) -> None:
        super().__init__(text)
        self.source = source
        self.max_values = max_values
        self.count = 0

    def fail(self, mark: Any, problem: str) -> SituatedError:
        return SituatedError(f"{self.source}:{mark.line + 1}:{mark.column + 1}: {problem}")

    def counted(self, weight: int, mark: Any) -> None:
        self.count += weight
        if self.count > self.max_values:
            raise self.fail(
                mark,
                f"the file stands for more than {self.max_values:,} values (an alias counts what it repeats)",
            )

    def scalar(self, event: Any) -> Any:
        tag = event.tag
        if tag is None and event.implicit[0]:
            # Most values of a world file are plain decimal numbers: these patterns are narrower than
            # PyYAML's int and float, which it would resolve them to, and int() and float() give what
            # its constructors would; the shortcut skips three calls per number.
            value = event.value
            if _DECIMAL_INT.fullmatch(value):
                return int(value)
            if _DECIMAL_FLOAT.fullmatch(value):
                return float(value)
        if tag is None or tag == "!":
            tag = self.resolve(nodes.ScalarNode, event.value, event.implicit)
        if tag == _MERGE:
            return _MERGE_KEY
        if tag in _COLLECTION_TAGS:
            raise self.fail(event.start_mark, f"a plain value cannot have the tag {tag}")
        node = nodes.ScalarNode(tag, event.value, event.start_mark, event.end_mark, event.style)
        construct = self.yaml_constructors.get(tag, self.yaml_constructors[None])
        return construct(self, node)

    def collection_tag(self, event: Any, default: str) -> None:
        if event.tag not in (None, "!", default):
            raise self.fail(event.start_mark, f"unsupported tag {event.tag} (only plain lists and mappings)")

    def build(self) -> Any:  # noqa: C901, PLR0912 - one branch per kind of event, read top to bottom
        """The single document's value (``None`` for an empty stream)."""
        self.get_event()  # the stream's start
        if self.check_event(events.StreamEndEvent):
            return None
        self.get_event()  # the document's start
        anchors: dict[str, tuple[Any, int]] = {}
        stack: list[_Open] = []
        while True:
            event: Any = self.get_event()
            if isinstance(event, events.SequenceStartEvent | events.MappingStartEvent):
                mapping = isinstance(event, events.MappingStartEvent)
                self.collection_tag(event, _MAP if mapping else _SEQ)
                if len(stack) >= MAX_DEPTH:
                    raise self.fail(event.start_mark, f"lists and mappings nested more than {MAX_DEPTH} deep")
                self.counted(1, event.start_mark)
                stack.append(_Open(mapping, event.anchor))
                continue
            if isinstance(event, events.AliasEvent):
                if event.anchor not in anchors:
                    raise self.fail(event.start_mark, f"unknown (or recursive) alias *{event.anchor}")
                value, weight = anchors[event.anchor]
                self.counted(weight, event.start_mark)
            elif isinstance(event, events.ScalarEvent):
                self.counted(1, event.start_mark)
                value, weight = self.scalar(event), 1
                if event.anchor is not None:
                    anchors[event.anchor] = (value, weight)
            else:  # the end of a list or mapping
                done = stack.pop()
                if done.mapping:
                    value = {}
                    # The keys written here win over merged ones, and earlier merged mappings over later ones.
                    for merged in reversed(done.merged):
                        value.update(merged)
                    value.update(zip(done.items[::2], done.items[1::2], strict=True))
                else:
                    value = done.items
                weight = done.weight
                if done.anchor is not None:
                    anchors[done.anchor] = (value, weight)
            if value is _MERGE_KEY and not (stack and stack[-1].mapping and not stack[-1].has_key):
                raise self.fail(event.start_mark, "<< (a merge key) may only be a mapping's key")
            if not stack:
                break
            self.place(stack[-1], value, weight, event.start_mark)
        if not self.check_event(events.DocumentEndEvent):
            raise self.fail(self.peek_event().start_mark, "expected the end of the document")
        self.get_event()
        if not self.check_event(events.StreamEndEvent):
            raise self.fail(self.peek_event().start_mark, "expected a single document, found another")
        return value

    def place(self, into: _Open, value: Any, weight: int, mark: Any) -> None:
        """Put ``value`` into the open list or mapping ``into``."""
        into.weight += weight
        if not into.mapping:
            into.items.append(value)
            return
        if not into.has_key:
            if value is not _MERGE_KEY:
                try:
                    first = into.keys.get(value)
                except TypeError:
                    problem = "a mapping key must be a plain value, not a list or mapping"
                    raise self.fail(mark, problem) from None
                if first is not None:
                    raise self.fail(mark, f"duplicate key {value!r} (first given at line {first})")
                into.keys[value] = mark.line + 1
            into.key, into.has_key = value, True
            return
        into.has_key = False
        if into.key is _MERGE_KEY:
            merged = value if isinstance(value, list) else [value]
            if not all(isinstance(m, dict) for m in merged):
                raise self.fail(mark, "a merge key (<<) needs a mapping or a list of mappings")
            into.merged.extend(merged)
            return
        into.items.extend((into.key, value))


def load_yaml(text: str, source: str, max_values: int = MAX_VALUES) -> Any:
    """The value of the YAML document ``text``; errors are one line naming ``source`` and the line.

    Duplicate mapping keys are refused, and so is a document standing for more
    than ``max_values`` values (aliases counted as what they repeat) or nested
    more than :data:`MAX_DEPTH` deep.
    """
    loader = _Loader(text, source, max_values)
    try:
        return loader.build()
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or "malformed YAML"
        raise SituatedError(f"{source}{line}: malformed YAML: {problem}") from None
    finally:
        loader.dispose()
