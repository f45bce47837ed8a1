"""Reading input files and checking their TOML tables: one validator for every file kind.

:func:`read_text` refuses what is not a readable UTF-8 text file (a
directory, a missing path, binary bytes, UTF-16) with one located message;
:func:`read_toml` adds the TOML parse. :class:`Table` wraps one TOML table:
every key is read through :meth:`Table.get` with a kind (number, integer,
boolean, string, vector...), so types are strict (``"false"`` is not a
boolean, ``"1.0"`` is not a number, NaN is not finite), and
:meth:`Table.finish` refuses keys that were never read, so a typo is an
error rather than a silently ignored setting. The mechanism spec
(:mod:`irod_mb.multibody.spec`) and the pipeline file
(:mod:`irod_mb.cases.pipeline_spec`) both use it, each with its own error
class.
"""

from __future__ import annotations

import codecs
import math
import pathlib
import tomllib
from typing import Any

from irod_mb.errors import InputError

__all__ = ["DOC_KEYS", "MAX_MAGNITUDE", "Table", "read_text", "read_toml"]

#: Keys allowed anywhere for documentation only (never read by the code).
DOC_KEYS = frozenset({"description", "note", "tag", "unit"})
#: Largest magnitude of an input number: finite but larger values overflow the computation (1e308 * 10 = inf),
#: and no physical quantity of a machine comes near it in SI units.
MAX_MAGNITUDE = 1e100
_UTF16_BOMS = (codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE, codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE)


def read_text(path: str | pathlib.Path, what: str, error: type[InputError] = InputError) -> str:
    """Read a UTF-8 text input file, refusing anything else with one located message.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    what : str
        What the file is, for messages (``"pipeline"``, ``"plant"``).
    error : type
        The exception class raised (a subclass of :class:`~irod_mb.errors.InputError`).

    Returns
    -------
    str
        The text (a UTF-8 byte-order mark is dropped).

    Raises
    ------
    InputError
        (as ``error``) The path is a directory, is missing or unreadable, or the
        bytes are binary, UTF-16/32 or not valid UTF-8.
    """
    path = pathlib.Path(path)
    if path.is_dir():
        raise error(f"{path}: is a directory, expected a {what} file")
    if not path.exists():
        raise error(f"{path}: {what} file not found (the path does not exist)")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} file ({exc.strerror or exc})") from None
    if data.startswith(_UTF16_BOMS) or b"\x00" in data:
        raise error(f"{path}: the {what} file is binary or UTF-16/UTF-32 encoded; save it as UTF-8 text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: the {what} file is not UTF-8 text (undecodable byte 0x{data[exc.start]:02x} "
                    f"at offset {exc.start}); save it as UTF-8") from None
    return text.removeprefix("\ufeff")


def read_toml(path: str | pathlib.Path, what: str, error: type[InputError] = InputError) -> dict:
    """Read and parse a TOML input file (see :func:`read_text` for the refusals).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    what : str
        What the file is, for messages.
    error : type
        The exception class raised (a subclass of :class:`~irod_mb.errors.InputError`).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    InputError
        (as ``error``) Unreadable file or a TOML syntax error.
    """
    text = read_text(path, what, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: TOML syntax error (malformed TOML): {exc}") from None


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Table:
    """One TOML table with strict, located key checks.

    Parameters
    ----------
    data : Any
        The parsed table (anything else is refused).
    where : str
        Its location for messages (``"[designs]"``, ``"[[signal]] #2"``).
    file : str
        The file, for messages.
    error : type
        Exception class raised.
    doc_keys : iterable of str
        Keys allowed without being read (documentation).
    """

    def __init__(self, data: Any, where: str, file: str, error: type[InputError] = InputError,
                 doc_keys=DOC_KEYS):
        self.where, self.file, self.error = where, str(file), error
        if not isinstance(data, dict):
            raise self.err(f"must be a table, found {type(data).__name__} {data!r:.60}")
        self.data = data
        self.used: set[str] = set()
        self.doc_keys = frozenset(doc_keys)

    def err(self, msg: str) -> InputError:
        """The error to raise, located at this table.

        Parameters
        ----------
        msg : str
            What is wrong.

        Returns
        -------
        InputError
            The error (of the table's class).
        """
        return self.error(f"{self.file}: {self.where}: {msg}")

    def has(self, key: str) -> bool:
        """Whether ``key`` is present (marks it as known).

        Parameters
        ----------
        key : str
            The key.

        Returns
        -------
        bool
            Whether present.
        """
        self.used.add(key)
        return key in self.data

    def get(self, key: str, kind, default=None, required: bool = False, *, lo=None, hi=None,
            lo_open: bool = False, choices=None):
        """Read ``key`` as ``kind``, checking its type and range.

        Parameters
        ----------
        key : str
            The key.
        kind : type or str
            ``float`` (finite number; integers accepted), ``int`` (an integer, not 3.0),
            ``bool``, ``str`` (non-empty), ``"vec3"``, ``"numlist"``, ``"strlist"``,
            ``"numdict"`` (table of finite numbers), ``"list"`` (an array), ``"table"``.
        default : Any
            Returned when the key is absent (not checked).
        required : bool
            Absent key is an error.
        lo, hi : float, optional
            Range of a number (``lo_open``: ``> lo`` instead of ``>= lo``).
        lo_open : bool
            Exclude ``lo`` itself.
        choices : sequence, optional
            Allowed values.

        Returns
        -------
        Any
            The checked value (numbers as float/int, lists as tuples).
        """
        self.used.add(key)
        if key not in self.data:
            if required:
                raise self.err(f"missing required key '{key}'")
            return default
        val = _convert(self, key, self.data[key], kind)
        if lo is not None and (val <= lo if lo_open else val < lo):
            raise self.err(f"'{key}' must be {'>' if lo_open else '>='} {lo}, found {val!r}")
        if hi is not None and val > hi:
            raise self.err(f"'{key}' must be <= {hi}, found {val!r}")
        if choices is not None and val not in choices:
            raise self.err(f"'{key}' must be one of {', '.join(map(repr, choices))}, found {val!r}")
        return val

    def sub(self, key: str, where: str | None = None, required: bool = False) -> Table:
        """The sub-table ``key`` (an empty table when absent and not required).

        Parameters
        ----------
        key : str
            The key.
        where : str, optional
            Location in messages (default ``<where>.<key>``).
        required : bool
            Absent key is an error.

        Returns
        -------
        Table
            The sub-table.
        """
        data = self.get(key, "table", default={}, required=required)
        return Table(data, where or f"{self.where}.{key}", self.file, self.error, self.doc_keys)

    def finish(self) -> None:
        """Refuse every key that was not read (a typo is an error, not a default)."""
        unknown = set(self.data) - self.used - self.doc_keys
        if unknown:
            raise self.err(f"unknown key(s) {sorted(unknown)}; known: {sorted(self.used)}")


def _magnitude(t: Table, key: str, values) -> None:
    big = [v for v in values if abs(v) > MAX_MAGNITUDE]
    if big:
        raise t.err(f"'{key}' = {big[0]!r} is too large (magnitude above {MAX_MAGNITUDE:g}, which overflows "
                    "the computation); check the units")


def _convert(t: Table, key: str, val, kind):
    if kind is float:
        if not _is_number(val):
            raise t.err(f"'{key}' must be a number, found {val!r}")
        val = float(val)
        if not math.isfinite(val):
            raise t.err(f"'{key}' must be finite, found {val!r} (not finite)")
        _magnitude(t, key, [val])
        return val
    if kind is int:
        if isinstance(val, bool) or not isinstance(val, int):
            raise t.err(f"'{key}' must be an integer, found {val!r}")
        return val
    if kind is bool:
        if not isinstance(val, bool):
            raise t.err(f"'{key}' must be true or false (unquoted), found {val!r}")
        return val
    if kind is str:
        if not isinstance(val, str) or not val:
            raise t.err(f"'{key}' must be a non-empty string, found {val!r}")
        return val
    if kind in ("vec3", "numlist"):
        if not isinstance(val, list) or not all(map(_is_number, val)) or (kind == "vec3" and len(val) != 3):
            what = "a list of 3 numbers" if kind == "vec3" else "a list of numbers"
            raise t.err(f"'{key}' must be {what}, found {val!r}")
        if not all(math.isfinite(v) for v in val):
            raise t.err(f"'{key}' must be finite, found {val!r} (not finite)")
        _magnitude(t, key, val)
        return tuple(float(v) for v in val)
    if kind == "strlist":
        if not isinstance(val, list) or not all(isinstance(v, str) and v for v in val):
            raise t.err(f"'{key}' must be a list of non-empty strings, found {val!r}")
        return tuple(val)
    if kind == "numdict":
        if not isinstance(val, dict) or not all(map(_is_number, val.values())):
            raise t.err(f"'{key}' must be a table of numbers, found {val!r}")
        bad = [k for k, v in val.items() if not math.isfinite(v)]
        if bad:
            raise t.err(f"'{key}.{bad[0]}' must be finite, found {val[bad[0]]!r} (not finite)")
        _magnitude(t, key, list(val.values()))
        return {k: float(v) for k, v in val.items()}
    if kind == "list":
        if not isinstance(val, list):
            raise t.err(f"'{key}' must be an array, found {type(val).__name__} {val!r:.60}")
        return val
    if kind == "table":
        if not isinstance(val, dict):
            raise t.err(f"'{key}' must be a table, found {type(val).__name__} {val!r:.60}")
        return val
    raise ValueError(f"unknown kind {kind!r}")  # a programming error, not bad input
