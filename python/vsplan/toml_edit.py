"""Editing keys of a TOML document in place (``vsplan calibrate --write``): keys, not lines.

:func:`set_keys` takes the document's text and ``{(section, key): value}``, and returns the text
with those keys set and every other byte kept: comments (also inside a multi-line array whose
elements change), line endings (CRLF stays CRLF), strings that happen to contain ``[motion]`` or
``key = ...``, dotted and quoted keys, the order and the spacing. It scans the document with a
small TOML lexer (strings, arrays, inline tables, headers, dotted and quoted keys), changes only the
spans of the values it sets, inserts new keys after the last key of their table, and then checks
its work: the result parsed again must equal the original document with exactly those keys
changed. What it cannot edit that way (a key inside an inline table, an array of tables, an array
with comments that changes length) is refused with a ValueError naming the file, the key and the
line, and the file is left alone.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["set_keys", "TomlEditError", "toml_value", "toml_key"]


class TomlEditError(ValueError):
    """A document that cannot be edited faithfully; the message names the file, the key and the line."""


_BARE = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


@dataclass
class _Value:
    start: int
    end: int
    kind: str                                   # "array", "inline", "string", "scalar"
    elements: list = field(default_factory=list)   # arrays: (start, end, has_comment) per element
    comments: bool = False                      # arrays: a comment anywhere inside


@dataclass
class _Entry:
    table: tuple          # the table the line is in ([header] path, () at the top)
    keys: tuple           # the key as written, dotted parts
    array_table: bool     # in a [[header]] table
    start: int            # where the line's key starts
    value: _Value
    line: int

    @property
    def path(self) -> tuple:
        return self.table + self.keys


class _Lexer:
    def __init__(self, text: str, source: str):
        self.t, self.n, self.source = text, len(text), source

    def line(self, i: int) -> int:
        return self.t.count("\n", 0, i) + 1

    def fail(self, i: int, what: str) -> TomlEditError:
        return TomlEditError(f"{self.source}:{self.line(i)}: {what}")

    def ws(self, i: int) -> int:
        while i < self.n and self.t[i] in " \t":
            i += 1
        return i

    def eol(self, i: int) -> int:
        """Past spaces, a comment and the line ending (or at the end)."""
        i = self.ws(i)
        if i < self.n and self.t[i] == "#":
            while i < self.n and self.t[i] != "\n":
                i += 1
        if i < self.n and self.t[i] == "\r":
            i += 1
        if i < self.n and self.t[i] == "\n":
            return i + 1
        if i >= self.n:
            return i
        raise self.fail(i, "expected the end of the line")

    def blank(self, i: int) -> tuple[int, bool]:
        """Past whitespace, newlines and comments (inside arrays); whether a comment was passed."""
        seen = False
        while i < self.n:
            c = self.t[i]
            if c in " \t\r\n":
                i += 1
            elif c == "#":
                seen = True
                while i < self.n and self.t[i] != "\n":
                    i += 1
            else:
                break
        return i, seen

    def string(self, i: int) -> int:
        t = self.t
        for q in ('"""', "'''"):
            if t.startswith(q, i):
                j = i + 3
                while j < self.n:
                    if q == '"""' and t[j] == "\\":
                        j += 2
                        continue
                    if t.startswith(q, j):
                        j += 3
                        extra = 0
                        while extra < 2 and j < self.n and t[j] == q[0]:
                            j, extra = j + 1, extra + 1
                        return j
                    j += 1
                raise self.fail(i, "unterminated multi-line string")
        q = t[i]
        j = i + 1
        while j < self.n and t[j] != "\n":
            if q == '"' and t[j] == "\\":
                j += 2
                continue
            if t[j] == q:
                return j + 1
            j += 1
        raise self.fail(i, "unterminated string")

    def simple_key(self, i: int) -> tuple[str, int]:
        t = self.t
        if i < self.n and t[i] in "\"'":
            j = self.string(i)
            return tomllib.loads(f"k = {t[i:j]}")["k"], j
        j = i
        while j < self.n and t[j] in _BARE:
            j += 1
        if j == i:
            raise self.fail(i, "expected a key")
        return t[i:j], j

    def key(self, i: int) -> tuple[tuple, int]:
        parts = []
        while True:
            k, i = self.simple_key(self.ws(i))
            parts.append(k)
            j = self.ws(i)
            if j < self.n and self.t[j] == ".":
                i = j + 1
                continue
            return tuple(parts), j

    def value(self, i: int, inside: bool = False) -> _Value:
        t = self.t
        if i >= self.n:
            raise self.fail(i, "expected a value")
        c = t[i]
        if c in "\"'":
            return _Value(i, self.string(i), "string")
        if c == "[":
            v = _Value(i, i, "array")
            j = i + 1
            while True:
                j, seen = self.blank(j)
                v.comments |= seen
                if j < self.n and t[j] == "]":
                    v.end = j + 1
                    return v
                e = self.value(j, inside=True)
                v.elements.append((e.start, e.end, e.comments))
                v.comments |= e.comments
                j, seen = self.blank(e.end)
                v.comments |= seen
                if j < self.n and t[j] == ",":
                    j += 1
                elif j < self.n and t[j] == "]":
                    v.end = j + 1
                    return v
                else:
                    raise self.fail(j, "expected ',' or ']' in an array")
        if c == "{":
            depth, j = 0, i
            while j < self.n:
                if t[j] in "\"'":
                    j = self.string(j)
                    continue
                if t[j] in "{[":
                    depth += 1
                elif t[j] in "}]":
                    depth -= 1
                    if depth == 0:
                        return _Value(i, j + 1, "inline")
                elif t[j] == "\n":
                    break
                j += 1
            raise self.fail(i, "unterminated inline table")
        stops = ",]}#\r\n" if inside else "#\r\n"
        j = i
        while j < self.n and t[j] not in stops:
            j += 1
        while j > i and t[j - 1] in " \t":
            j -= 1
        if j == i:
            raise self.fail(i, "expected a value")
        return _Value(i, j, "scalar")

    def document(self) -> tuple[list[_Entry], dict[tuple, tuple[int, int, bool]]]:
        """The key/value lines and the [headers] ({path: (start, end of its line, array)})."""
        entries: list[_Entry] = []
        headers: dict[tuple, tuple[int, int, bool]] = {}
        table: tuple = ()
        array = False
        i = 0
        t = self.t
        while i < self.n:
            i = self.ws(i)
            if i >= self.n:
                break
            c = t[i]
            if c in "\r\n":
                i += 1
                continue
            if c == "#":
                i = self.eol(i)
                continue
            if c == "[":
                array = t.startswith("[[", i)
                parts, j = self.key(i + (2 if array else 1))
                close = "]]" if array else "]"
                if not t.startswith(close, j):
                    raise self.fail(j, f"expected '{close}'")
                table = parts
                end = self.eol(j + len(close))
                headers[parts] = (i, end, array)
                i = end
                continue
            keys, j = self.key(i)
            if j >= self.n or t[j] != "=":
                raise self.fail(j, "expected '=' after a key")
            v = self.value(self.ws(j + 1))
            entries.append(_Entry(table, keys, array, i, v, self.line(i)))
            i = self.eol(v.end)
        return entries, headers


def toml_key(k: str) -> str:
    """A key as TOML: bare where it may be, else quoted."""
    return k if k and set(k) <= _BARE else toml_value(str(k))


def toml_value(v: Any) -> str:
    """A value as TOML that reads back to the same value (strings with control characters
    escaped, floats at full precision)."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        out = []
        for ch in v:
            o = ord(ch)
            if ch == "\\":
                out.append("\\\\")
            elif ch == '"':
                out.append('\\"')
            elif o < 0x20 or o == 0x7F:
                out.append({"\n": "\\n", "\t": "\\t", "\r": "\\r", "\b": "\\b", "\f": "\\f"}.get(ch, f"\\u{o:04X}"))
            elif 0xD800 <= o <= 0xDFFF:
                raise TypeError(f"cannot write a lone surrogate (U+{o:04X}) to TOML")
            else:
                out.append(ch)
        return '"' + "".join(out) + '"'
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(e) for e in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(str(k))} = {toml_value(e)}" for k, e in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _same(old: Any, new: Any) -> bool:
    if isinstance(old, bool) or isinstance(new, bool):
        return old is new or old == new
    if isinstance(old, (int, float)) and isinstance(new, (int, float)):
        return math.isclose(float(old), float(new), rel_tol=1e-12, abs_tol=0.0)
    if isinstance(old, list) and isinstance(new, (list, tuple)):
        return len(old) == len(new) and all(_same(a, b) for a, b in zip(old, new))
    try:
        import numpy as np

        if isinstance(new, np.ndarray):
            return _same(old, new.tolist())
    except ImportError:  # pragma: no cover
        pass
    return old == new


def _plain(v: Any) -> Any:
    """A value as TOML reads it back (NumPy arrays and scalars as lists and numbers)."""
    return tomllib.loads(f"v = {toml_value(v)}")["v"]


def _lookup(doc: dict, path: tuple) -> Any:
    for p in path:
        if not isinstance(doc, dict) or p not in doc:
            return _MISSING
        doc = doc[p]
    return doc


_MISSING = object()


def set_keys(text: str, values: dict[tuple[str, str], Any], *, force: bool = False,
             source: str = "<scenario>") -> tuple[str, list[str]]:
    """``text`` with each ``(section, key)`` of ``values`` set to its value (in file units);
    returns (new text, the "section.key" names changed). A key already set to another value is
    replaced only with ``force`` (TomlEditError naming it otherwise); one set to the same value is
    left as it is. Raises TomlEditError (a ValueError) naming the file and the line when the text
    is not valid TOML, or when a key cannot be edited without changing anything else."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise TomlEditError(f"{source}: not valid TOML: {e}") from None
    lex = _Lexer(text, source)
    entries, headers = lex.document()
    nl = "\r\n" if "\r\n" in text else "\n"    # new lines end as the file's do
    edits: list[tuple[int, int, str]] = []       # (start, end, replacement) spans of the text
    appended: dict[str, list[str]] = {}          # new [section]s at the end
    changed: list[str] = []
    expected = copy.deepcopy(doc)

    for (sec, key), value in values.items():
        name = f"{sec}.{key}"
        new_text = toml_value(value)
        new_value = _plain(value)
        current = _lookup(doc, (sec, key))
        section = _lookup(doc, (sec,))
        if section is not _MISSING and not isinstance(section, dict):
            raise TomlEditError(f"{source}: {sec}: is not a table (an array of tables or a value); cannot set {name}")
        if current is not _MISSING and _same(current, new_value):
            continue
        if current is not _MISSING and not force:
            raise TomlEditError(f"{source}: {name}: already set to {toml_value(current)}; give --force (force=True) to "
                                f"replace it with {new_text}")
        exact = [e for e in entries if e.path == (sec, key) and not e.array_table]
        holder = [e for e in entries if e.path == (sec,) and e.value.kind == "inline"]
        if holder:
            e = holder[0]
            raise TomlEditError(f"{source}:{e.line}: {name}: set inside the inline table "
                                f"{'.'.join(e.path)} = {{...}}; vsplan does not rewrite inline tables: write it as "
                                f"a [{sec}] table, or set {name} = {new_text} by hand")
        if exact:
            e = exact[0]
            v = e.value
            if v.kind == "array" and isinstance(new_value, list) and len(v.elements) == len(new_value) \
                    and not any(c for _, _, c in v.elements):
                # Element by element: the layout and the comments between elements are kept.
                for (s, t_, _), item in zip(v.elements, value if not hasattr(value, "tolist") else value.tolist()):
                    edits.append((s, t_, toml_value(item)))
            elif v.kind == "array" and v.comments:
                raise TomlEditError(f"{source}:{e.line}: {name}: an array with comments inside ({len(v.elements)} "
                                    "elements); replacing it would lose them (a new length, or comments inside its "
                                    f"elements): set {name} = {new_text} by hand")
            else:
                edits.append((v.start, v.end, new_text))
        else:
            in_header = [e for e in entries if e.table == (sec,) and not e.array_table]
            dotted = [e for e in entries if e.table == () and len(e.keys) >= 2 and e.keys[0] == sec]
            if (sec,) in headers and headers[(sec,)][2]:
                raise TomlEditError(f"{source}:{lex.line(headers[(sec,)][0])}: {sec}: an array of tables "
                                    f"[[{sec}]]; cannot set {name}")
            if (sec,) in headers:
                after = max([lex.eol(e.value.end) for e in in_header] or [headers[(sec,)][1]])
                edits.append((after, after, _line_before(text, after, nl) + f"{toml_key(key)} = {new_text}{nl}"))
            elif dotted:
                after = max(lex.eol(e.value.end) for e in dotted)
                edits.append((after, after, _line_before(text, after, nl)
                              + f"{toml_key(sec)}.{toml_key(key)} = {new_text}{nl}"))
            else:
                appended.setdefault(sec, []).append(f"{toml_key(key)} = {new_text}")
        expected.setdefault(sec, {})[key] = new_value
        changed.append(name)

    out = text
    for s, e, r in sorted(edits, key=lambda x: (x[0], x[1]), reverse=True):
        out = out[:s] + r + out[e:]
    if appended:
        if out and not out.endswith("\n"):
            out += nl
        for sec, lines in appended.items():
            out += nl + f"[{toml_key(sec)}]" + nl + nl.join(lines) + nl
    if changed:
        try:
            again = tomllib.loads(out)
        except tomllib.TOMLDecodeError as e:
            raise TomlEditError(f"{source}: cannot set {', '.join(changed)} without breaking the file ({e}); "
                                "it is left unchanged: set them by hand") from None
        if again != expected:
            raise TomlEditError(f"{source}: cannot set {', '.join(changed)} without changing other keys; it is "
                                "left unchanged: set them by hand")
    return out, changed


def _line_before(text: str, at: int, nl: str) -> str:
    """A line ending to put before an insertion at ``at`` when the line there has none (the end)."""
    return "" if at == 0 or text[at - 1] == "\n" else nl
