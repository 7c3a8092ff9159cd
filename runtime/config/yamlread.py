"""YAML as the project reads it: the safe loader, YAML 1.2 numbers, bounded input.

Every preset, rig, model file and `--set` value goes through `parse_yaml`, which refuses
(with the file, the field and what is allowed) what PyYAML would otherwise crash on, hang
on or read differently from what the author meant:

* nesting deeper than MAX_DEPTH (PyYAML's composer recurses: RecursionError);
* aliases (`*a`) that expand to more than MAX_VALUES values: a few lines of nested aliases
  expand to a tree that validation walks for hours (yaml.safe_dump writes aliases for a
  repeated object, so a few are allowed);
* a key given twice (PyYAML keeps the last silently);
* numbers that YAML 1.1 (PyYAML) and YAML 1.2 read differently: `010` (1.1: octal 8,
  1.2: 10), `0o10`, `0b11`, `1:30` (1.1: 90), `1_000`; refused, not guessed. Hexadecimal
  `0x1F` (alike in both) is read in files, for EtherCAT identities, but refused in a
  `--set` value, where `duration_s=0x10` is a slip, not a duration;
* integers longer than MAX_INT_DIGITS (Python refuses to convert 4300 digits and more);
* files that are not regular files (a FIFO blocks `open` for ever) or longer than
  MAX_FILE_BYTES, checked before a byte is read.

Booleans are YAML 1.2's too: only true/false (1.1's yes/no/on/off stay strings, which a
boolean field then refuses by name).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.scanner import ScannerError

from runtime.errors import ConfigError

MAX_FILE_BYTES = 256 * 1024  # the largest preset is ~3 kB; a generated ILC table fits too
MAX_DEPTH = 32  # the schema nests 6 levels deep
MAX_INT_DIGITS = 30  # the largest integer field (sim.seed) has 19 digits
MAX_VALUES = 100_000  # values of the document with every alias expanded
MAX_SHOWN_CHARS = 60  # of a refused value in a message

_INT_TAG, _FLOAT_TAG, _BOOL_TAG = "tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool"
_MERGE_TAG = "tag:yaml.org,2002:merge"
_YAML11_TAG = "tag:motionbench,2026:yaml11-number"  # resolved here only, refused by `_check_node`
_ALLOWED_TAGS = frozenset({_INT_TAG, _FLOAT_TAG, _BOOL_TAG, "tag:yaml.org,2002:str", "tag:yaml.org,2002:null",
                           "tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"})

_INT12 = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")  # YAML 1.2 core schema, decimal only
_FLOAT12 = re.compile(r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
                          |[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$""", re.X)
_HEX = re.compile(r"^[-+]?0x[0-9a-fA-F]+$")  # read alike by YAML 1.1 and 1.2 (EtherCAT ids)
_BOOL12 = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
# what PyYAML (YAML 1.1) reads as a number and YAML 1.2 does not, or reads differently
_YAML11_NUMBER = re.compile(r"""^(?:[-+]?0[0-9_]+(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?  # 010, 00.5
                               |[-+]?0[xX][0-9a-fA-F]*_[0-9a-fA-F_]*|[-+]?0[oO][0-7_]+|[-+]?0[bB][01_]+
                               |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?  # 1:30, 1:30.5
                               |[-+]?[0-9_]*_[0-9_]*(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?)$""", re.X)


def _is_replaced_resolver(tag: str) -> bool:
    # numbers and booleans get YAML 1.2's rules below; 1.2 has no implicit timestamps
    return tag in (_INT_TAG, _FLOAT_TAG, _BOOL_TAG, "tag:yaml.org,2002:timestamp")


class Yaml12Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 numbers and booleans and a bounded nesting depth."""

    yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if not _is_replaced_resolver(tag)]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    # the scanner's cost grows with the square of the flow nesting ([[[... or {a: {a: ...):
    # 5000 levels took 2 s, 20 s on a loaded machine; refused as it opens, before that
    def fetch_flow_sequence_start(self) -> None:
        self._check_flow_depth()
        super().fetch_flow_sequence_start()

    def fetch_flow_mapping_start(self) -> None:
        self._check_flow_depth()
        super().fetch_flow_mapping_start()

    def _check_flow_depth(self) -> None:
        if self.flow_level >= MAX_DEPTH:
            raise ScannerError(None, None, f"nested more than {MAX_DEPTH} levels deep; allowed: at most "
                               f"{MAX_DEPTH} levels", self.get_mark())

    def compose_node(self, parent: Node | None, index: Any) -> Node:
        event = self.peek_event()
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ComposerError(None, None, f"nested more than {MAX_DEPTH} levels deep; allowed: at most "
                                    f"{MAX_DEPTH} levels", event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# a 1.1 number first: its patterns overlap the 1.2 ones only where 1.1 and 1.2 disagree
Yaml12Loader.add_implicit_resolver(_YAML11_TAG, _YAML11_NUMBER, list("-+0123456789"))
Yaml12Loader.add_implicit_resolver(_BOOL_TAG, _BOOL12, list("tTfF"))
Yaml12Loader.add_implicit_resolver(_INT_TAG, _INT12, list("-+0123456789"))
Yaml12Loader.add_implicit_resolver(_INT_TAG, _HEX, list("-+0"))
Yaml12Loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT12, list("-+0123456789."))


def parse_yaml(text: str, source: str, lines: bool = True, hex_ints: bool = True) -> Any:
    """Parse YAML text as described above; every refusal names `source`, the line (unless
    `lines` is False: a `--set` value has one) and, where there is one, the field.
    `hex_ints` False refuses hexadecimal integers too (`--set` values).

    Raises:
        ConfigError: the text is not valid YAML or holds something refused above.
    """
    try:  # the reader checks the characters as the loader is made: inside the try
        loader = Yaml12Loader(text)
    except yaml.YAMLError as exc:
        raise ConfigError([_yaml_error_line(exc, source)]) from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        values = _expanded_size(node, {})
        if values > MAX_VALUES:
            raise ConfigError([f"{source}: its aliases (*name) expand to {values} values; allowed: at most "
                               f"{MAX_VALUES}"])
        problems: list[str] = []
        _check_node(node, "", _Where(source, lines, hex_ints), problems)
        if problems:
            raise ConfigError(problems)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise ConfigError([_yaml_error_line(exc, source)]) from None
    finally:
        loader.dispose()


def _yaml_error_line(exc: yaml.YAMLError, source: str) -> str:
    mark = getattr(exc, "problem_mark", None)
    where = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
    problem = (getattr(exc, "problem", None) or str(exc)).splitlines()[0]  # the reader's has a 2nd line
    return f"{source}{where}: not valid YAML: {problem}"


def _expanded_size(node: Node, memo: dict[int, int]) -> int:
    """Values in the document once every alias is expanded; each shared node counted once
    per use but computed once (the composed document is a DAG, depth <= MAX_DEPTH)."""
    if id(node) not in memo:
        children = [n for pair in node.value for n in pair] if isinstance(node, MappingNode) else (
            node.value if isinstance(node, SequenceNode) else [])
        memo[id(node)] = min(1 + sum(_expanded_size(child, memo) for child in children), 10 * MAX_VALUES)
    return memo[id(node)]


class _Where:
    """How a refusal names its place: `file:line: field.path`, or `--set PATH` alone."""

    def __init__(self, source: str, lines: bool, hex_ints: bool) -> None:
        self.source, self.lines, self.hex_ints = source, lines, hex_ints
        self.checked: set[int] = set()  # nodes shared through aliases are checked once

    def __call__(self, node: Node, path: str) -> str:
        at = f"{self.source}:{node.start_mark.line + 1}" if self.lines else self.source
        return f"{at}: {path}" if path else at


def _check_node(node: Node, path: str, where: _Where, problems: list[str]) -> None:
    """Refusals that need the field's path: duplicate keys, 1.1 numbers, long integers."""
    if id(node) in where.checked:
        return
    where.checked.add(id(node))
    if node.tag not in _ALLOWED_TAGS and node.tag != _YAML11_TAG:
        problems.append(f"{where(node, path or '(top level)')}: not valid YAML here: tag {node.tag} refused "
                        "(allowed: plain values, mappings and lists)")
    elif isinstance(node, ScalarNode):
        problem = scalar_problem(node.tag, node.value, where.hex_ints)
        if problem:
            problems.append(f"{where(node, path)}: {problem}")
    elif isinstance(node, SequenceNode):
        for index, item in enumerate(node.value):
            _check_node(item, f"{path}.{index}" if path else str(index), where, problems)
    elif isinstance(node, MappingNode):
        _check_mapping(node, path, where, problems)


def _check_mapping(node: MappingNode, path: str, where: _Where, problems: list[str]) -> None:
    seen: dict[str, int] = {}
    for key_node, value_node in node.value:
        if not isinstance(key_node, ScalarNode) or key_node.tag == _MERGE_TAG:
            problems.append(f"{where(key_node, path or '(top level)')}: a key must be a plain name "
                            "(not a mapping, a list or a << merge)")
            continue
        key = key_node.value
        field = f"{path}.{key}" if path else key
        if key in seen:
            problems.append(f"{where(key_node, field)}: given twice (first on line {seen[key]}); "
                            "allowed: each key once")
            continue
        seen[key] = key_node.start_mark.line + 1
        _check_node(value_node, field, where, problems)


def scalar_problem(tag: str, text: str, hex_ints: bool = True) -> str | None:
    """Why a plain value is refused, or None: a YAML 1.1 number, an integer too long."""
    if tag == _INT_TAG and _HEX.match(text) and not hex_ints:
        return f"{shorten(text)} is hexadecimal; allowed here: decimal numbers only, e.g. 16"
    if tag == _INT_TAG and _HEX.match(text) and len(text) <= MAX_INT_DIGITS:
        return None
    if tag == _YAML11_TAG:
        return (f"{shorten(text)} is read differently by YAML 1.1 and YAML 1.2 (leading zeros, 0x/0o/0b, "
                "1:30 or _ in a number) and is refused; write a plain decimal number such as 10 or 0.5")
    if tag == _INT_TAG and len(text.lstrip("+-")) > MAX_INT_DIGITS:
        return f"an integer of {len(text.lstrip('+-'))} digits refused; allowed: at most {MAX_INT_DIGITS} digits"
    if tag == _INT_TAG and not _INT12.match(text):
        return f"{shorten(text)} given as !!int is not a decimal integer; allowed: digits only, e.g. 10"
    if tag == _FLOAT_TAG and not (_FLOAT12.match(text) or _INT12.match(text)):
        return f"{shorten(text)} given as !!float is not a YAML 1.2 number; allowed: e.g. 0.5 or 1e-3"
    return None


def shorten(value: Any, limit: int = MAX_SHOWN_CHARS) -> str:
    """repr of a value for a message, cut to `limit` characters with its length said."""
    text = value if isinstance(value, str) else repr(value)
    shown = repr(text) if isinstance(value, str) else text
    if len(shown) <= limit:
        return shown
    return f"{shown[:limit]}... ({len(text)} characters)"


def read_config_file(path: Path, max_bytes: int = MAX_FILE_BYTES) -> str:
    """The text of a config file: a regular file of at most `max_bytes`, UTF-8.

    Checked before reading: a FIFO, a device or a socket would block or never end.

    Raises:
        ConfigError: no such file, not a regular file, too long, unreadable.
    """
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ConfigError([f"{path}: no such file"]) from None
    except OSError as exc:
        raise ConfigError([f"{path}: cannot be read: {exc.strerror}"]) from None
    problem = _file_problem(info, max_bytes)
    if problem:
        raise ConfigError([f"{path}: {problem}"])
    try:  # O_NONBLOCK: were it swapped for a FIFO since the stat, opening must not wait for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError([f"{path}: cannot be read: {exc.strerror}"]) from None
    with os.fdopen(fd, "rb") as file:
        problem = _file_problem(os.fstat(fd), max_bytes)
        if problem:
            raise ConfigError([f"{path}: {problem}"])
        data = file.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ConfigError([f"{path}: longer than {max_bytes} bytes; allowed: at most {max_bytes} bytes"])
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError([f"{path}: not UTF-8 text (byte {exc.start}); allowed: UTF-8 YAML"]) from None


def _file_problem(info: os.stat_result, max_bytes: int) -> str | None:
    if stat.S_ISDIR(info.st_mode):
        return "a folder, not a file"
    if not stat.S_ISREG(info.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else "a socket" if stat.S_ISSOCK(info.st_mode)
                else "a device" if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "not a regular file")
        return f"{kind}, not a regular file; allowed: a YAML file"
    if info.st_size > max_bytes:
        return f"{info.st_size} bytes long; allowed: at most {max_bytes} bytes"
    return None
