"""Reading a spec's YAML: PyYAML's safe loader, refusing duplicate keys.

:mod:`.spec` turns :class:`DuplicateKeyError` into a ``SpecError`` naming the file, the field
and both lines.
"""

from __future__ import annotations

from typing import Any

import yaml

__all__ = ["SpecLoader", "DuplicateKeyError"]


class DuplicateKeyError(yaml.YAMLError):
    """A key repeated in one mapping: `where` (the mapping's field path), `key`, both lines."""

    def __init__(self, where: str, key: str, first: int, second: int) -> None:
        super().__init__(f"duplicate key {key!r}")
        self.where, self.key, self.first, self.second = where, key, first, second


class SpecLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader, refusing a key repeated in one mapping (YAML keeps the last one
    silently: `mass: 2.0` then `mass: 3.0` would give 3.0). The document's nodes are checked
    before any mapping is constructed, so the error names the field path and both lines."""

    def construct_document(self, node: yaml.Node) -> Any:
        self._check_unique(node, "", set())
        return super().construct_document(node)

    def _check_unique(self, node: yaml.Node, where: str, seen: set[int]) -> None:
        if id(node) in seen:  # an alias of a node already checked (or a recursive one)
            return
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            lines: dict[tuple[str, str], int] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    continue
                if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *base` may override
                    continue
                k = (key_node.tag, key_node.value)
                line = key_node.start_mark.line + 1
                if k in lines:
                    raise DuplicateKeyError(where, key_node.value, lines[k], line)
                lines[k] = line
                sub = f"{where}.{key_node.value}" if where else str(key_node.value)
                self._check_unique(value_node, sub, seen)
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                self._check_unique(item, f"{where}[{i}]", seen)
