"""Reading YAML the user gave us: safe, bounded loaders only, one message for every way it can be broken.

Bounded before anything is built (`BoundedLoader`): the file's size, the nesting depth, the
number of values once aliases are expanded (a "billion laughs" file of a few hundred bytes
stands for 10⁹ values), the length of one value, and the digits of an integer. Tags are
those of the YAML core schema (`yaml.SafeLoader`) and whatever a subclass adds; any
``!!python/...`` tag is refused, never constructed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import read_text_file

#: Largest YAML file read [bytes]: a motion file of 1,000 bases on 7 joints is ~200 KB.
MAX_YAML_BYTES = 8_000_000
#: Deepest nesting of mappings and lists.
MAX_DEPTH = 64
#: Most values in a document, counting every value an alias stands for (a motion of 1,000 bases on 7
#: joints has ~7,000; PyYAML builds ~60,000 values a second on this machine's class of CPU).
MAX_VALUES = 100_000
#: Longest scalar (a string or a number) [characters].
MAX_SCALAR = 100_000
#: Most digits of an integer (a float's range is its own limit); in any base, at most 100 bits.
MAX_INT_DIGITS = 30
MAX_INT_BITS = 100


class _Refused(yaml.YAMLError):
    """The document exceeds one of the bounds, or holds a value its tag cannot be; the message says which."""


class BoundedLoader(yaml.SafeLoader):
    """`yaml.SafeLoader` that refuses documents too deep, too many-valued (aliases expanded),
    with overlong values or integers of more than `MAX_INT_DIGITS` digits."""

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self._values = 0
        self._depth = 0
        self._sizes: dict[int, int] = {}

    def _count(self, n: int) -> None:
        self._values += n
        if self._values > MAX_VALUES:
            raise _Refused(f"it stands for more than {MAX_VALUES:,} values (aliases expanded); a KinTeach file has far "
                          "fewer")

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            anchored = self.anchors.get(self.peek_event().anchor)
            self._count(self._sizes.get(id(anchored), 1) if anchored is not None else 1)
            return super().compose_node(parent, index)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(f"it nests deeper than {MAX_DEPTH} levels")
        before = self._values
        self._count(1)
        node = super().compose_node(parent, index)
        self._depth -= 1
        self._sizes[id(node)] = self._values - before
        return node

    def compose_scalar_node(self, anchor):
        node = super().compose_scalar_node(anchor)
        if len(node.value) > MAX_SCALAR:
            raise _Refused(f"a value at line {node.start_mark.line + 1} is {len(node.value):,} characters long "
                          f"(at most {MAX_SCALAR:,})")
        return node

    def construct_yaml_int(self, node):
        digits = sum(ch.isalnum() for ch in node.value)
        if digits > MAX_INT_DIGITS:
            raise _Refused(f"the integer at line {node.start_mark.line + 1} has {digits} digits (at most {MAX_INT_DIGITS})")
        value = super().construct_yaml_int(node)
        if abs(value).bit_length() > MAX_INT_BITS:
            raise _Refused(f"the integer at line {node.start_mark.line + 1} is too large (at most {MAX_INT_DIGITS} digits)")
        return value

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep)
        except (KeyError, AttributeError, ValueError, TypeError, OverflowError, IndexError):
            # PyYAML's own constructors fail this way on a scalar their tag cannot be ("!!bool maybe",
            # "!!timestamp foo", a 13th month, "!!int abc").
            if not isinstance(node, yaml.ScalarNode):
                raise
            kind = node.tag.rsplit(":", 1)[-1]
            raise _Refused(f"the value {node.value[:40]!r} at line {node.start_mark.line + 1} is not a valid {kind}") from None


BoundedLoader.add_constructor("tag:yaml.org,2002:int", BoundedLoader.construct_yaml_int)


def load_yaml(path: Path, what: str, loader: type[BoundedLoader] = BoundedLoader) -> Any:
    """Parsed YAML of ``path``; ``loader`` must be `BoundedLoader` or a subclass of it.

    Raises `InputError` naming the file for a missing, unreadable or oversized file, bad YAML,
    a document beyond the bounds above, or a tag the loader does not allow
    (``!!python/object/apply:...`` never constructs anything).
    """
    if not issubclass(loader, BoundedLoader):
        raise TypeError("YAML is read with BoundedLoader or a subclass of it")
    text = read_text_file(path, what, max_bytes=MAX_YAML_BYTES)
    return parse_yaml(text, f"{what} {path}", loader)


def parse_yaml(text: str, where: str, loader: type[BoundedLoader] = BoundedLoader) -> Any:
    """`load_yaml` for text already read; ``where`` names it in messages ("motion file x.yaml")."""
    try:
        return yaml.load(text, Loader=loader)  # noqa: S506 - BoundedLoader is a SafeLoader
    except _Refused as exc:
        raise InputError(f"{where} refused: {exc}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(exc.problem or exc.context or "invalid YAML").split())
        if isinstance(exc, yaml.constructor.ConstructorError) and "tag" in problem:
            tag = problem.split("tag", 1)[1].strip()
            raise InputError(f"{where} refused: a tag that is not allowed{at}: {tag} (only plain YAML values are "
                             "allowed)") from None
        raise InputError(f"{where} refused: not valid YAML{at}: {problem}") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{where} refused: not valid YAML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise InputError(f"{where} refused: it nests too deeply; not a KinTeach file") from None
    except MemoryError:
        raise InputError(f"{where} refused: it is too large to read; not a KinTeach file") from None
    except (ValueError, OverflowError, TypeError, KeyError, AttributeError, IndexError):  # past the bounds: still an answer
        raise InputError(f"{where} refused: it holds a value that cannot be read (out of range or of the wrong kind); "
                         "not a KinTeach file") from None
