"""The safe xacro expansion: a xacro document as data (docs/security.md).

xacro evaluates ``${...}`` with Python's ``eval`` (its check for ``__`` names only looks at the
top level of an expression) and ``$(eval ...)`` with full builtins, reads any file it is told to
(``<xacro:include>``, ``xacro.load_yaml``) and looks up environment variables (``$(env)``,
``$(optenv)``). Unless the user trusts the file, vsplan expands it with:

* ``${...}`` evaluated by :class:`Evaluator`, a small interpreter of Python's expression syntax
  (never ``eval``): numbers, strings, lists, tuples, dicts, arithmetic, comparisons, ``a if c
  else b``, subscripts, comprehensions, calls of an allowed list of functions (xacro's math and
  ``python`` helpers, ``xacro.arg``, ``xacro.load_yaml`` restricted like an include, ...) and a few
  string, list and dict methods; no attribute of anything else, no name starting with ``_``, no
  lambda, bounded sizes and a bounded amount of work;
* ``$(arg)``, ``$(find)`` and ``$(dirname)`` only: ``$(eval)``, ``$(env)``, ``$(optenv)`` and
  ``$(cwd)`` are refused;
* files read (includes, YAML) only below the xacro file's folder or an entry of the package
  search path, each a regular file of bounded size (:func:`vsplan.files.read_text`);
* a bounded number of macro calls.

A refusal is an :class:`XacroRefused` naming the construct; the caller adds the file and line.
"""

from __future__ import annotations

import ast
import math
import operator
import os
from pathlib import Path

from vsplan import files as vfiles

MAX_SIZE = 10_000_000        # elements of a string, list or range an expression may build
MAX_STEPS = 2_000_000        # expression nodes evaluated in one expansion
MAX_MACRO_CALLS = 100_000    # macro calls in one expansion
MAX_INCLUDE_BYTES = 16 << 20  # one included xacro or YAML file


class XacroRefused(ValueError):
    """A construct the safe expansion does not run: ``construct`` names it as written, ``needle``
    is text to find it by in the source (for the line)."""

    def __init__(self, construct: str, why: str, *, needle: str | None = None):
        super().__init__(f"{construct}: {why}")
        self.construct = construct
        self.why = why
        self.needle = needle


_BIN = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod, ast.Pow: operator.pow,
        ast.BitAnd: operator.and_, ast.BitOr: operator.or_, ast.BitXor: operator.xor,
        ast.LShift: operator.lshift, ast.RShift: operator.rshift}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos, ast.Not: operator.not_, ast.Invert: operator.invert}
_CMP = {ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
        ast.Gt: operator.gt, ast.GtE: operator.ge, ast.Is: operator.is_, ast.IsNot: operator.is_not,
        ast.In: lambda a, b: a in b, ast.NotIn: lambda a, b: a not in b}

# Methods of plain values an expression may call, by type.
_METHODS = {
    str: {"lower", "upper", "strip", "lstrip", "rstrip", "split", "rsplit", "startswith", "endswith", "join",
          "find", "rfind", "count", "index", "capitalize", "title", "isdigit", "isalpha", "isalnum", "replace",
          "splitlines"},
    list: {"index", "count"},
    tuple: {"index", "count"},
    dict: {"get", "keys", "values", "items"},
}
_PLAIN = (int, float, bool, str, type(None), complex)

_BUILTINS = {"list", "dict", "len", "str", "float", "int", "bool", "min", "max", "round", "abs", "all", "any",
             "sorted", "sum", "tuple", "zip", "enumerate", "reversed", "map", "filter", "set", "frozenset",
             "divmod", "ord", "repr", "range"}
_MATH_REFUSED = {"factorial", "comb", "perm"}     # unbounded work on big integers
_XACRO_FUNCTIONS = {"arg", "dotify", "tokenize", "fatal", "message", "warning", "error", "print_location",
                    "abs_filename", "load_yaml"}


class _Method:
    """An allowed method of a plain value, bound to it (the only callables that are not functions)."""

    __slots__ = ("fn", "name")

    def __init__(self, fn, name):
        self.fn, self.name = fn, name

    def __repr__(self):
        return f"<method {self.name}>"


def _bounded_range(*args):
    r = range(*args)
    if len(r) > MAX_SIZE:
        raise XacroRefused(f"range{args}", f"more than {MAX_SIZE} elements")
    return r


def _check_size(value, what, budget=None):
    """``value`` unless it is a sequence of more than MAX_SIZE elements; with ``budget`` (an
    Evaluator) its size also counts against the elements the whole expansion may build (many
    values of nearly the limit are as bad as one beyond it)."""
    if isinstance(value, (str, list, tuple, dict, set, frozenset, range)):
        n = len(value)
        if n > MAX_SIZE:
            raise XacroRefused(what, f"builds a value of more than {MAX_SIZE} elements")
        if budget is not None and not isinstance(value, range):
            budget.built += n
            if budget.built > 2 * MAX_SIZE:
                raise XacroRefused(what, f"builds more than {2 * MAX_SIZE} elements in one expansion")
    return value


class Evaluator:
    """Evaluates the expressions of one expansion. ``functions`` maps id() of each function an
    expression may reach to the function it calls instead (itself, or a restricted version)."""

    def __init__(self, functions: dict[int, object], namespace_type: type, yaml_dict_type: type | None):
        self.functions = functions
        self.namespace_type = namespace_type
        self.yaml_dict_type = yaml_dict_type
        self.steps = 0
        self.built = 0      # elements of the strings and sequences built so far (_check_size)

    # xacro's safe_eval(expr, globals, locals) signature
    def __call__(self, expr, globals_, locals_=None):
        text = expr.strip() if isinstance(expr, str) else expr
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError:
            raise
        symbols = locals_ if locals_ is not None else globals_
        return self._eval(tree.body, symbols, [], text)

    # -- values

    def _value(self, v, what):
        """A value reached by a name or an attribute: plain data, a namespace, or an allowed function."""
        if isinstance(v, (_PLAIN, list, tuple, dict, set, frozenset, range, _Method)) or isinstance(v, self.namespace_type):
            return v
        if callable(v):
            f = self.functions.get(id(v))
            if f is None:
                raise XacroRefused(what, "is a function the safe expansion does not allow", needle=what)
            return f
        raise XacroRefused(what, f"reaches a {type(v).__name__} object, which the safe expansion does not allow",
                           needle=what)

    def _lookup(self, name, symbols, scopes, src):
        if name.startswith("_"):
            raise XacroRefused(name, "names starting with '_' are not allowed", needle=name)
        for scope in reversed(scopes):
            if name in scope:
                return scope[name]
        try:
            v = symbols[name]
        except KeyError:
            raise NameError(f"name '{name}' is not defined") from None
        return self._value(v, name)

    def _attribute(self, obj, name, src):
        if name.startswith("_"):
            raise XacroRefused(f".{name}", "attributes starting with '_' are not allowed", needle="." + name)
        if isinstance(obj, self.namespace_type):
            try:
                return self._value(obj[name], name)
            except KeyError:
                raise NameError(f"name '{name}' is not defined") from None
        if self.yaml_dict_type is not None and isinstance(obj, self.yaml_dict_type) and name not in _METHODS[dict]:
            try:
                return self._value(obj[name], name)
            except (KeyError, AttributeError) as e:
                raise AttributeError(str(e)) from None
        for kind, names in _METHODS.items():
            if isinstance(obj, kind) and name in names:
                return _Method(getattr(obj, name), f"{kind.__name__}.{name}")
        raise XacroRefused(f".{name}", f"attribute of a {type(obj).__name__} value; the safe expansion allows "
                           "attributes of namespaces and YAML tables and a few string, list and dict methods",
                           needle="." + name)

    # -- the interpreter

    def _eval(self, node, symbols, scopes, src):
        self.steps += 1
        if self.steps > MAX_STEPS:
            raise XacroRefused("${...}", f"more than {MAX_STEPS} evaluation steps in one expansion")
        ev = lambda n: self._eval(n, symbols, scopes, src)  # noqa: E731
        t = type(node)
        if t is ast.Constant:
            return node.value
        if t is ast.Name:
            return self._lookup(node.id, symbols, scopes, src)
        if t is ast.Attribute:
            return self._attribute(ev(node.value), node.attr, src)
        if t is ast.BinOp:
            a, b = ev(node.left), ev(node.right)
            op = type(node.op)
            if op not in _BIN:
                raise XacroRefused(type(node.op).__name__, "operator not allowed")
            self._check_binop(op, a, b)
            return _check_size(_BIN[op](a, b), "an expression", self)
        if t is ast.UnaryOp:
            return _UNARY[type(node.op)](ev(node.operand))
        if t is ast.BoolOp:
            if isinstance(node.op, ast.And):
                v = True
                for e in node.values:
                    v = ev(e)
                    if not v:
                        return v
                return v
            v = False
            for e in node.values:
                v = ev(e)
                if v:
                    return v
            return v
        if t is ast.Compare:
            left = ev(node.left)
            for op, right_node in zip(node.ops, node.comparators):
                right = ev(right_node)
                if not _CMP[type(op)](left, right):
                    return False
                left = right
            return True
        if t is ast.IfExp:
            return ev(node.body) if ev(node.test) else ev(node.orelse)
        if t in (ast.List, ast.Tuple, ast.Set):
            items = []
            for e in node.elts:
                if isinstance(e, ast.Starred):
                    items.extend(ev(e.value))
                else:
                    items.append(ev(e))
            _check_size(items, "a list", self)
            return items if t is ast.List else tuple(items) if t is ast.Tuple else set(items)
        if t is ast.Dict:
            out = {}
            for k, v in zip(node.keys, node.values):
                if k is None:
                    out.update(ev(v))
                else:
                    out[ev(k)] = ev(v)
            return out
        if t is ast.Subscript:
            obj = ev(node.value)
            if not isinstance(obj, (list, tuple, str, dict, range)):
                raise XacroRefused("[...]", f"subscript of a {type(obj).__name__} value")
            return obj[ev(node.slice)]
        if t is ast.Slice:
            return slice(*(None if p is None else ev(p) for p in (node.lower, node.upper, node.step)))
        if t is ast.Call:
            return self._call(node, symbols, scopes, src)
        if t in (ast.ListComp, ast.SetComp, ast.GeneratorExp, ast.DictComp):
            return self._comprehension(node, symbols, scopes, src)
        if t is ast.JoinedStr:
            return "".join(str(ev(v)) for v in node.values)
        if t is ast.FormattedValue:
            v = ev(node.value)
            if not isinstance(v, _PLAIN):
                raise XacroRefused("f-string", f"formats a {type(v).__name__} value")
            spec = "" if node.format_spec is None else ev(node.format_spec)
            if node.conversion == ord("r"):
                v = repr(v)
            elif node.conversion in (ord("s"), ord("a")):
                v = str(v)
            return format(v, spec)
        names = {ast.Lambda: "lambda", ast.NamedExpr: "':='", ast.Await: "await", ast.Yield: "yield"}
        raise XacroRefused(names.get(t, t.__name__), "not allowed in a safe expansion",
                           needle="lambda" if t is ast.Lambda else None)

    @staticmethod
    def _check_binop(op, a, b):
        ints = isinstance(a, int) and isinstance(b, int)
        if op is ast.Pow and ints and abs(a) > 1 and b > 4096:
            raise XacroRefused(f"{a} ** {b}", "an integer power too large")
        if op is ast.LShift and ints and b > 4096:
            raise XacroRefused(f"{a} << {b}", "a shift too large")
        if op is ast.Mult:
            for s, n in ((a, b), (b, a)):
                if isinstance(s, (str, list, tuple)) and isinstance(n, int) and len(s) * max(n, 0) > MAX_SIZE:
                    raise XacroRefused("*", f"repeats a sequence to more than {MAX_SIZE} elements")

    def _call(self, node, symbols, scopes, src):
        fn = self._eval(node.func, symbols, scopes, src)
        args, kwargs = [], {}
        for a in node.args:
            if isinstance(a, ast.Starred):
                args.extend(self._eval(a.value, symbols, scopes, src))
            else:
                args.append(self._eval(a, symbols, scopes, src))
        for k in node.keywords:
            v = self._eval(k.value, symbols, scopes, src)
            if k.arg is None:
                kwargs.update(v)
            else:
                kwargs[k.arg] = v
        if isinstance(fn, _Method):
            if fn.name == "str.replace" and len(args) >= 2 and isinstance(args[0], str) and isinstance(args[1], str):
                s = fn.fn.__self__
                if args[0] and len(s) + s.count(args[0]) * len(args[1]) > MAX_SIZE:
                    raise XacroRefused("str.replace", f"builds a string of more than {MAX_SIZE} characters")
            return _check_size(fn.fn(*args, **kwargs), fn.name, self)
        if not callable(fn) or id(fn) not in self._allowed_ids:
            name = getattr(fn, "__name__", type(fn).__name__)
            raise XacroRefused(f"{name}(...)", "not a function the safe expansion allows")
        return _check_size(fn(*args, **kwargs), getattr(fn, "__name__", "a call"), self)

    @property
    def _allowed_ids(self):
        ids = getattr(self, "_ids", None)
        if ids is None:
            ids = self._ids = {id(f) for f in self.functions.values()}
        return ids

    def _comprehension(self, node, symbols, scopes, src):
        out = []
        scope: dict = {}
        scopes = scopes + [scope]

        def bind(target, value):
            if isinstance(target, ast.Name):
                if target.id.startswith("_"):
                    raise XacroRefused(target.id, "names starting with '_' are not allowed", needle=target.id)
                scope[target.id] = value
            elif isinstance(target, (ast.Tuple, ast.List)):
                values = list(value)
                if len(values) != len(target.elts):
                    raise ValueError(f"cannot unpack {len(values)} values into {len(target.elts)}")
                for t, v in zip(target.elts, values):
                    bind(t, v)
            else:
                raise XacroRefused(type(target).__name__, "not allowed as a comprehension target")

        def loop(k):
            if k == len(node.generators):
                if isinstance(node, ast.DictComp):
                    out.append((self._eval(node.key, symbols, scopes, src), self._eval(node.value, symbols, scopes, src)))
                else:
                    out.append(self._eval(node.elt, symbols, scopes, src))
                if len(out) > MAX_SIZE:
                    raise XacroRefused("a comprehension", f"more than {MAX_SIZE} elements")
                return
            g = node.generators[k]
            for item in self._eval(g.iter, symbols, scopes, src):
                self.steps += 1
                if self.steps > MAX_STEPS:
                    raise XacroRefused("${...}", f"more than {MAX_STEPS} evaluation steps in one expansion")
                bind(g.target, item)
                if all(self._eval(c, symbols, scopes, src) for c in g.ifs):
                    loop(k + 1)

        loop(0)
        if isinstance(node, ast.DictComp):
            return dict(out)
        return set(out) if isinstance(node, ast.SetComp) else out


def allowed_functions(xacro_module, safe_load_yaml) -> dict[int, object]:
    """id() -> the function to call, for each function xacro's symbols expose that the safe
    expansion allows (load_yaml, directly or through a deprecation wrapper, becomes
    ``safe_load_yaml``); builtins by name, math's functions but the unbounded ones."""
    out: dict[int, object] = {}
    symbols = xacro_module._global_symbols
    ns_type = xacro_module.NameSpace

    def add(name, obj, namespace):
        if not callable(obj) or isinstance(obj, ns_type):
            return
        if name == "load_yaml":
            out[id(obj)] = safe_load_yaml
        elif name == "range":
            out[id(obj)] = _bounded_range
        elif namespace in ("", "python") and name in _BUILTINS:
            out[id(obj)] = obj
        elif namespace in ("", "math") and name not in _MATH_REFUSED and getattr(obj, "__module__", None) == "math":
            out[id(obj)] = obj
        elif namespace in ("", "xacro") and name in _XACRO_FUNCTIONS:
            out[id(obj)] = obj

    for name, obj in symbols.items():
        if isinstance(obj, ns_type):
            for k, v in dict.items(obj):
                add(k, v, name)
        else:
            add(name, obj, "")
    for f in (safe_load_yaml, _bounded_range):
        out[id(f)] = f
    return out


# ---------------------------------------------------------------- files and substitution args

ALLOWED_SUBSTITUTIONS = ("arg", "find", "dirname")


def check_substitution(s: str) -> None:
    """``$(...)`` text: refuse every command but $(arg), $(find) and $(dirname)."""
    import re

    for m in re.finditer(r"\$\(\s*([^\s)]*)", s):
        word = m.group(1)
        if word not in ALLOWED_SUBSTITUTIONS:
            what = {"eval": "runs Python code", "env": "reads an environment variable",
                    "optenv": "reads an environment variable", "cwd": "reads the current directory"}.get(
                        word, "is not a substitution the safe expansion allows")
            raise XacroRefused(f"$({word} ...)" if word != "cwd" else "$(cwd)", what, needle="$(" + word)


def inside(path: str | os.PathLike, roots: list[Path]) -> bool:
    """Whether ``path`` (symbolic links resolved) lies in one of ``roots``."""
    real = Path(os.path.realpath(path))
    return any(real == r or r in real.parents for r in roots)


def locate(needle: str | None, files: list[str]) -> tuple[str, int] | None:
    """The first file of ``files`` and the line in it where ``needle`` occurs."""
    if not needle:
        return None
    for f in files:
        try:
            text = vfiles.read_text(f, "xacro", MAX_INCLUDE_BYTES)
        except ValueError:
            continue
        i = text.find(needle)
        if i >= 0:
            return f, text.count("\n", 0, i) + 1
    return None
