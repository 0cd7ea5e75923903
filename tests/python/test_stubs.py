"""The type stubs of the engine module (python/vsplan/_core.pyi, scripts/stubs) against the module
itself: every function and method the stubs declare takes the parameters the module's own
signature lists, in the same order, with a default exactly where the module has one; and no
parameter is typed typing.Any (scripts/stub_types.py names the real type of each)."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

import pytest

import vsplan._core as core

ROOT = Path(__file__).resolve().parents[2]
STUB = ROOT / "python" / "vsplan" / "_core.pyi"


def _stub_tree() -> ast.Module:
    return ast.parse(STUB.read_text())


def _split_top(s: str) -> list[str]:
    """Splits a parameter list at the commas outside brackets and quotes."""
    out, depth, cur, quote = [], 0, "", None
    for ch in s:
        if quote:
            cur += ch
            if ch == quote:
                quote = None
            continue
        if ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    if cur.strip():
        out.append(cur.strip())
    return out


def _runtime_params(obj) -> list[tuple[str, bool]] | None:
    """(name, has default) of each parameter in pybind11's signature line, without self; None for
    overloaded functions and objects without one."""
    doc = getattr(obj, "__doc__", None) or ""
    first = doc.lstrip().split("\n", 1)[0]
    m = re.match(r"^[A-Za-z_][A-Za-z_0-9]*\((.*)\)( -> .*)?$", first)
    if not m or first.startswith("Overloaded"):
        return None
    out = []
    for p in _split_top(m.group(1)):
        if p in ("*", "/"):
            continue
        if p.startswith("**") or p.startswith("*"):
            out.append((p.split(":")[0].strip(), False))
            continue
        name = p.split(":", 1)[0].split("=", 1)[0].strip()
        if name == "self":
            continue
        out.append((name, "=" in p))
    return out


def _stub_params(fn: ast.FunctionDef) -> list[tuple[str, bool]]:
    a = fn.args
    pos = a.posonlyargs + a.args
    defaults = [False] * (len(pos) - len(a.defaults)) + [True] * len(a.defaults)
    out = [(arg.arg, d) for arg, d in zip(pos, defaults) if arg.arg != "self"]
    if a.vararg:
        out.append(("*" + a.vararg.arg, False))
    out += [(arg.arg, d is not None) for arg, d in zip(a.kwonlyargs, a.kw_defaults)]
    if a.kwarg:
        out.append(("**" + a.kwarg.arg, False))
    return out


def _stub_functions():
    """(qualified name, runtime object, stub FunctionDef) of every non-overloaded stub function."""
    tree = _stub_tree()
    found = []

    def overloaded(fn):
        return any(isinstance(d, ast.Name) and d.id == "overload" or
                   isinstance(d, ast.Attribute) and d.attr == "overload" for d in fn.decorator_list)

    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not overloaded(node) and hasattr(core, node.name):
            found.append((node.name, getattr(core, node.name), node))
        if isinstance(node, ast.ClassDef) and hasattr(core, node.name):
            cls = getattr(core, node.name)
            for sub in node.body:
                if isinstance(sub, ast.FunctionDef) and not overloaded(sub) and not any(
                        isinstance(d, ast.Name) and d.id == "property" or
                        isinstance(d, ast.Attribute) and d.attr in ("setter", "getter") for d in sub.decorator_list):
                    obj = getattr(cls, sub.name, None)
                    if obj is not None:
                        found.append((f"{node.name}.{sub.name}", obj, sub))
    return found


def test_the_stubs_declare_the_module_s_signatures():
    checked = 0
    wrong = []
    for name, obj, fn in _stub_functions():
        runtime = _runtime_params(obj)
        if runtime is None:
            continue
        checked += 1
        stub = _stub_params(fn)
        if stub != runtime:
            wrong.append(f"{name}: stub {stub} != module {runtime}")
    assert checked > 150, f"only {checked} signatures compared: the stub or the module changed shape"
    assert not wrong, "python/vsplan/_core.pyi is stale (run scripts/stubs):\n" + "\n".join(wrong[:20])


def test_no_parameter_is_typed_any():
    anys = []
    for node in ast.walk(_stub_tree()):
        if isinstance(node, ast.arg) and node.annotation is not None:
            if ast.unparse(node.annotation).replace(" ", "") in ("typing.Any", "typing.Any|None"):
                anys.append(node.arg)
        if isinstance(node, ast.FunctionDef) and node.returns is not None and ast.unparse(node.returns) == "typing.Any":
            anys.append(f"{node.name} (return)")
    assert not anys, f"typing.Any in _core.pyi for {sorted(set(anys))}: name their type in scripts/stub_types.py"


def test_the_stub_types_step_was_applied():
    spec = importlib.util.spec_from_file_location("stub_types", ROOT / "scripts" / "stub_types.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = STUB.read_text()
    assert mod.retype(text) == text


@pytest.mark.parametrize("name", ["simulate", "plan", "propagate", "Model.__init__", "Robot.fk"])
def test_a_stale_stub_would_be_seen(name):
    """The comparison can fail: a parameter dropped from the stub's copy is reported."""
    for qual, obj, fn in _stub_functions():
        if qual == name:
            stub = _stub_params(fn)
            assert stub == _runtime_params(obj)
            assert stub[:-1] != _runtime_params(obj)
            return
    pytest.fail(f"{name} not found in the stubs")
