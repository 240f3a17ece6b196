"""The YAML schema reader every manip file uses: strict YAML, and a :class:`Node` that reads
a mapping key by key, naming the file, the key path and the line in every error.

Strict: duplicate keys are refused, YAML 1.2 exponents are numbers, files are read through
:mod:`manip.files` (regular, bounded, UTF-8). A :class:`Node` refuses missing and unknown
keys, wrong units, non-numbers, NaN and infinities, and values outside :data:`PLAUSIBLE`.
Used by the parameter files (:mod:`manip.model.params`), the motor tests (:mod:`manip.model.drive`),
movements (:mod:`manip.movements.library`), playback scripts (:mod:`manip.movements.playback`) and identified
models (:mod:`manip.analysis.identify`).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import yaml

from manip.errors import ParameterError as ParameterError
from manip.files import UnreadableFile, read_text

#: The plausible range of each quantity, by unit: (smallest positive value, largest
#: magnitude). Wider than any small arm needs and narrower than any typo: 1e300 V, a mass
#: of 1e-300 kg or 1 count per revolution are refused. Listed in the parameter files' header.
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "m": (1e-9, 10.0),
    "kg": (1e-4, 1e3),
    "kg m^2": (1e-9, 1e2),
    "rad": (1e-6, 100.0),
    "rad/s": (1e-6, 100.0),
    "rad/s^2": (1e-3, 1e4),
    "counts/rev": (4, 1 << 24),
    "m/s^2": (0.1, 100.0),
    "N m/A": (1e-4, 100.0),
    "V s/rad": (1e-4, 100.0),
    "ohm": (1e-3, 1e4),
    "N m s/rad": (1e-6, 1e3),
    "N m": (1e-6, 1e3),
    "1": (1e-3, 1e4),
    "Hz": (10.0, 10_000.0),
    "V": (0.1, 32.767),  # the protocol carries volts as int16 millivolts
    "s": (1e-6, 3600.0),
    "V/rad, V/(rad s), V s/rad": (1e-9, 1e6),
}

#: What a name may be (robot, joint, link, drive, friction set, movement): it becomes part
#: of file names, CSV columns and URDF, so never a path, a newline or a quote.
NAME_RULE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
NAME_RULE_TEXT = "1-64 letters, digits, '_', '-' or '.', starting with a letter or digit"


def is_name(value: object) -> bool:
    """Whether ``value`` is a string that follows :data:`NAME_RULE` (the whole string)."""
    return isinstance(value, str) and NAME_RULE.fullmatch(value) is not None


# --------------------------------------------------------------------------- YAML reading


class StrictLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
    """SafeLoader (libyaml's when PyYAML has it: ~10x faster) that refuses duplicate keys
    and remembers each mapping's line."""


def _construct_mapping(loader: StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in seen:
            raise ParameterError(
                loader.name,
                str(key),
                f"duplicate key (first at line {seen[key] + 1}); each key may appear once",
                key_node.start_mark.line + 1,
            )
        seen[key] = key_node.start_mark.line
    mapping = LineDict(loader.construct_pairs(node, deep=True))
    mapping.line = node.start_mark.line + 1
    mapping.key_lines = {k: seen[k] + 1 for k in seen}
    return mapping


class LineDict(dict):
    line: int | None = None
    key_lines: dict = {}


StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.1 (PyYAML) reads 1e3, 1.0e3 and 485e-3 as text: a number needs a dot and a signed
# exponent there. Read them as YAML 1.2 and every reader of numbers does.
StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def read_yaml(path: Path, kind: str = "parameter file") -> Any:
    """The YAML document of a ``kind`` of file (see :mod:`manip.files`), and its text."""
    try:
        text = read_text(path, kind)
    except UnreadableFile as exc:
        raise ParameterError(path, "", exc.reason) from None
    return load_yaml(text, str(path)), text


def load_yaml(text: str, source: str) -> Any:
    """The document of YAML ``text`` read strictly; ``source`` names it in errors."""
    loader = StrictLoader(text)
    loader.name = source
    try:
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise ParameterError(
            source, "", f"not valid YAML: {getattr(exc, 'problem', exc)}", mark.line + 1 if mark else None
        ) from None
    except RecursionError:
        raise ParameterError(source, "", "not a usable YAML document: nested too deeply") from None
    finally:
        loader.dispose()


class Node:
    """A mapping being read: tracks its key path, and which keys were consumed."""

    def __init__(
        self,
        data: Any,
        path: str,
        file: str,
        provenance: dict[str, str],
        error_type: type[ParameterError] = ParameterError,
        units: dict[str, tuple[float, float]] | None = None,
    ):
        """``error_type``: the error its checks raise (a movement file's are MovementErrors);
        ``units``: the plausible range of each unit it reads (default :data:`PLAUSIBLE`)."""
        self.file, self.path, self.provenance, self.error_type = file, path, provenance, error_type
        self.units = PLAUSIBLE if units is None else units
        if not isinstance(data, dict):
            raise error_type(file, path, f"expected a mapping, got {describe(data)}", self._line(data))
        self.data = data
        self._used: set[str] = set()

    def _line(self, data: Any = None, key: str | None = None) -> int | None:
        if data is None:
            data = getattr(self, "data", None)
        if key is not None and isinstance(data, LineDict):
            return data.key_lines.get(key, data.line)
        return getattr(data, "line", None)

    def error(self, key: str | None, message: str) -> ParameterError:
        """The error to raise about ``key`` (None: this mapping), with its file, key path and line."""
        return self.error_type(self.file, self.where(key), message, self._line(key=key))

    def line(self, key: str) -> int | None:
        """The line of ``key`` in the file (None when the reader did not record it)."""
        return self._line(key=key)

    def where(self, key: str | None) -> str:
        """The dotted key path of ``key`` in the file (None: this mapping's own)."""
        return self._join(key)

    def _join(self, key: str | None) -> str:
        if key is None:
            return self.path
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise self.error(key, "missing key")
        self._used.add(key)
        return self.data[key]

    def child(self, key: str) -> Node:
        return Node(self.raw(key), self._join(key), self.file, self.provenance, self.error_type, self.units)

    def string(self, key: str, allowed: tuple[str, ...] | None = None) -> str:
        value = self.raw(key)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"expected a non-empty string, got {describe(value)}")
        if allowed is not None and value not in allowed:
            raise self.error(key, f"{value!r} is not allowed; allowed: {', '.join(allowed)}")
        return value

    def unit(self, expected: str | list[str] | dict[str, str], key: str = "unit") -> None:
        """Check the ``unit`` entry a file written by manip carries beside its values (one
        unit, one per column or one per key): the numbers are read in ``expected``, never
        converted, so a file in any other unit is refused."""
        got = self.raw(key)
        if got != expected:
            raise self.error(key, f"the values are read in {expected!r}, the file says {got!r}")

    def keys(self) -> list[str]:
        """The keys of a mapping whose keys are names (drives, friction sets, movements)."""
        for key in self.data:
            if not is_name(key):
                raise self.error(str(key), f"{key!r} is not a usable name: {NAME_RULE_TEXT}")
        return list(self.data)

    def name(self, key: str) -> str:
        """A string that is a usable name (:data:`NAME_RULE`)."""
        value = self.string(key)
        if not is_name(value):
            raise self.error(key, f"{value!r} is not a usable name: {NAME_RULE_TEXT}")
        return value

    def quantity(
        self,
        key: str,
        unit: str,
        *,
        length: int | None = None,
        positive: bool = False,
        nonnegative: bool = False,
        integer: bool = False,
        allow_estimated: bool = False,
        optional: tuple[str, ...] = (),
    ) -> Any:
        """Read ``{value, unit, source[, estimated]}``; a scalar, or a list of ``length``.

        ``optional`` names extra numeric keys the mapping may carry (>= 0); with them the
        result is ``(value, {key: number})``.
        """
        node = self.child(key)
        extras = {name: node.number(node.raw(name), name, nonnegative=True) for name in optional if name in node.data}
        source = node.string("source")
        got_unit = node.raw("unit")
        if str(got_unit) != unit:
            raise node.error("unit", f"unit must be {unit!r}, got {got_unit!r}")
        estimated = False
        if allow_estimated:
            est = node.raw("estimated")
            if not isinstance(est, bool):
                raise node.error("estimated", f"expected true or false, got {describe(est)}")
            estimated = est
        raw = node.raw("value")
        if unit not in self.units:
            raise node.error("unit", f"{unit!r} is not a unit this file may use")
        plausible = self.units[unit]
        if length is None:
            value: Any = node.number(
                raw, "value", positive=positive, nonnegative=nonnegative, integer=integer, plausible=plausible
            )
        else:
            if not isinstance(raw, list) or len(raw) != length:
                raise node.error("value", f"expected a list of {length} numbers, got {describe(raw)}")
            value = tuple(
                node.number(
                    v, f"value[{i}]", positive=positive, nonnegative=nonnegative, integer=integer, plausible=plausible
                )
                for i, v in enumerate(raw)
            )
        node.done()
        self.provenance[node.path] = source
        if optional:
            return value, extras
        return (value, estimated) if allow_estimated else value

    def number(
        self,
        value: Any,
        key: str,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        integer: bool = False,
        plausible: tuple[float, float] | None = None,
    ) -> float | int:
        """A finite number; ``plausible`` = (smallest positive, largest magnitude) bounds it."""
        if isinstance(value, bool):
            raise self.error(
                key, f"expected a number, got the boolean {value!r} (YAML reads yes/no/on/off as booleans)"
            )
        if isinstance(value, str):
            hint = " (a number in quotes is text: write it without them)" if _looks_numeric(value) else ""
            raise self.error(key, f"expected a number, got the string {value!r}{hint}")
        if not isinstance(value, (int, float)):
            raise self.error(key, f"expected a number, got {describe(value)}")
        if not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if integer and (not isinstance(value, int) or value <= 0):
            raise self.error(key, f"expected a positive whole number, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value!r}")
        if nonnegative and value < 0:
            raise self.error(key, f"must be >= 0, got {value!r}")
        if plausible is not None:
            smallest, largest = plausible
            if abs(value) > largest:
                raise self.error(key, f"{value!r} is implausible: at most {largest:g} in magnitude")
            if (positive or integer) and value < smallest:
                raise self.error(key, f"{value!r} is implausibly small: at least {smallest:g}")
        return value if integer else float(value)

    def list(self, key: str, length: int | None = None) -> list:
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.error(key, f"expected a list, got {describe(value)}")
        if length is not None and len(value) != length:
            raise self.error(key, f"expected {length} entries, got {len(value)}")
        return value

    def item(self, key: str, index: int, data: Any) -> Node:
        return Node(data, f"{self._join(key)}[{index}]", self.file, self.provenance, self.error_type, self.units)

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self._used]
        if unknown:
            known = ", ".join(sorted(self._used))
            raise self.error(str(unknown[0]), f"unknown key; allowed here: {known}")


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def describe(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:50] + '...'}"  # never a whole foreign file
