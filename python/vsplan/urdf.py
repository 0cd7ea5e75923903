"""Robot description files: xacro expansion, package paths, and the chains a URDF holds.

A path ending in ``.xacro`` is expanded with the ``xacro`` package from PyPI (``pip install
vsplan[xacro]``), without ROS: ``$(find pkg)`` and ``package://pkg/...`` resolve through a
search path (``package_path=``, the scenario's ``robot.package_path``, else the environment's
``VSPLAN_PACKAGE_PATH``, else ``ROS_PACKAGE_PATH``), whose entries are package directories or
folders holding them (found by name or by their ``package.xml``). Mesh files are not needed
for kinematics: those that cannot be found are left as they are, with a note.
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
import os
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from vsplan import _xacro_safe as safe
from vsplan import files
from vsplan._core import urdf_links

log = logging.getLogger("vsplan.urdf")

_XACRO_NS = "http://www.ros.org/wiki/xacro"
_lock = threading.Lock()  # xacro keeps its state in module globals


# ---------------------------------------------------------------- search path

def search_path(package_path: str | os.PathLike | Iterable | None = None) -> list[Path]:
    """The package search path: ``package_path`` (a path, a list of paths, or one string
    separated by ``os.pathsep``), else ``VSPLAN_PACKAGE_PATH``, else ``ROS_PACKAGE_PATH``.

    Raises ValueError naming the entry and where it came from when a given entry is not a
    directory (``ROS_PACKAGE_PATH`` belongs to ROS: its missing entries are skipped).
    """
    if package_path is not None:
        source = "package_path"
        entries = _split(package_path, source)
    elif os.environ.get("VSPLAN_PACKAGE_PATH"):
        source = "VSPLAN_PACKAGE_PATH"
        entries = _split(os.environ["VSPLAN_PACKAGE_PATH"], source)
    elif os.environ.get("ROS_PACKAGE_PATH"):
        return [Path(e) for e in _split(os.environ["ROS_PACKAGE_PATH"], "ROS_PACKAGE_PATH") if Path(e).is_dir()]
    else:
        return []
    out = []
    for e in entries:
        p = Path(e).expanduser()
        if not p.is_dir():
            what = "does not exist" if not p.exists() else "is not a directory"
            raise ValueError(f"{source}: the search path entry '{e}' {what}")
        out.append(p.resolve())
    return out


def _split(value, source: str) -> list[str]:
    if isinstance(value, (str, os.PathLike)):
        parts = str(value).split(os.pathsep)
    elif isinstance(value, Iterable):
        parts = []
        for v in value:
            if not isinstance(v, (str, os.PathLike)):
                raise ValueError(f"{source}: expected paths (str), got {type(v).__name__}")
            parts.append(str(v))
    else:
        raise ValueError(f"{source}: expected a path, a list of paths or a '{os.pathsep}'-separated string, "
                         f"got {type(value).__name__}")
    return [p for p in parts if p]


def _package_name(package_xml: Path) -> str | None:
    try:
        name = ET.parse(package_xml).getroot().findtext("name")
    except (ET.ParseError, OSError):
        return None
    return name.strip() if name else None


def find_package(name: str, path: list[Path]) -> Path:
    """The directory of package ``name`` on the search path: an entry of that name, a
    directory of that name in an entry (or in its ``share/``), or a directory below an entry
    whose ``package.xml`` names it. Raises ValueError when none does."""
    for root in path:
        for cand in (root, root / name, root / "share" / name):
            if cand.name == name and cand.is_dir():
                return cand
    for root in path:
        for dirpath, dirnames, filenames in os.walk(root):
            depth = len(Path(dirpath).relative_to(root).parts)
            if "package.xml" in filenames and _package_name(Path(dirpath) / "package.xml") == name:
                return Path(dirpath)
            dirnames[:] = [] if depth >= 4 else [d for d in dirnames if not d.startswith(".")]
    where = ", ".join(str(p) for p in path) or "empty"
    raise ValueError(f"package '{name}' not found on the package search path ({where}); give it with "
                     "package_path= (scenario: robot.package_path) or VSPLAN_PACKAGE_PATH")


def resolve_uri(uri: str, path: list[Path], *, base_dir: Path | None = None) -> Path:
    """A file named by ``package://pkg/rel``, ``file://...`` or a path (relative to base_dir)."""
    if uri.startswith("package://"):
        pkg, _, rel = uri[len("package://"):].partition("/")
        return find_package(pkg, path) / rel
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    p = Path(uri)
    return p if p.is_absolute() or base_dir is None else base_dir / p


# ---------------------------------------------------------------- xacro

@dataclass
class Description:
    """A robot description read from a file: the URDF text and the notes taken on the way."""
    xml: str
    source: str
    notes: list[str] = field(default_factory=list)


class _Recorder(dict):
    """The argument table xacro consults: remembers which names the document declares."""

    def __init__(self, values):
        super().__init__(values)
        self.declared: set[str] = set()

    def __contains__(self, key):  # xacro: `if name not in args` while processing <xacro:arg>
        self.declared.add(key)
        return super().__contains__(key)


#: Whether xacro files are trusted when a caller does not say (``trust_xacro=None``): False
#: unless set for a block with :func:`trusting` (the CLI's ``--trust-xacro``).
_TRUST: contextvars.ContextVar[bool] = contextvars.ContextVar("vsplan_trust_xacro", default=False)


@contextlib.contextmanager
def trusting(trust: bool = True):
    """Within the block, xacro files are expanded with the full xacro language (Python code,
    environment variables, any file) when the caller gives no ``trust_xacro``; the CLI's
    ``--trust-xacro``."""
    token = _TRUST.set(bool(trust))
    try:
        yield
    finally:
        _TRUST.reset(token)


def trusted(trust_xacro: bool | None) -> bool:
    """``trust_xacro`` as given, or the default of the block (:func:`trusting`) when None."""
    if trust_xacro is None:
        return _TRUST.get()
    if not isinstance(trust_xacro, bool):
        raise ValueError(f"trust_xacro: expected True or False, got {type(trust_xacro).__name__}")
    return trust_xacro


_TRUST_HINT = ("a robot description is data unless trusted: pass trust_xacro=True, --trust-xacro, or set "
               "robot.trust_xacro = true in the scenario, if you trust this file to run code")


def expand_xacro(path: str | os.PathLike, args: Mapping[str, object] | None = None,
                 *, package_path=None, trust_xacro: bool | None = None) -> Description:
    """Expand a xacro file to URDF text. ``args`` sets its ``<xacro:arg>`` values by name.

    Unless ``trust_xacro`` (default: False, or the block's :func:`trusting`), the expansion is
    safe (vsplan._xacro_safe, docs/security.md): no Python code runs (``${...}`` is evaluated by a
    restricted interpreter, ``$(eval)`` is refused), no environment variable is read (``$(env)``,
    ``$(optenv)``, ``$(cwd)``), and files are read only below the xacro file's folder and the
    package search path; a refused construct is named with its file and line.

    Raises ValueError naming the file: when xacro is not installed, when the file does not
    expand (xacro's own message), when an argument is not declared by the file, when a
    package it needs is not on the search path, or when a construct is refused.
    """
    try:
        import xacro
        import xacro.substitution_args as subst
    except ImportError:
        raise ValueError(f"path: '{path}' is a xacro file; expanding it needs the xacro package "
                         "(pip install 'vsplan[xacro]' or pip install xacro)") from None
    trust = trusted(trust_xacro)
    path = Path(path)
    top_text = files.read_text(path, "xacro", files.MAX_URDF_BYTES)
    values: dict[str, str] = {}
    for k, v in (args or {}).items():
        if not isinstance(k, str):
            raise ValueError(f"xacro_args: expected names (str), got {type(k).__name__}")
        values[k] = v if isinstance(v, str) else ("true" if v is True else "false" if v is False else str(v))
    search = search_path(package_path)
    roots = [Path(os.path.realpath(path.parent))] + [Path(os.path.realpath(p)) for p in search]
    table = _Recorder(values)

    def find(pkg):
        return str(find_package(pkg, search))

    def abs_filename_spec(spec, original=xacro.abs_filename_spec):
        if spec.startswith("package://") or spec.startswith("file://"):
            return str(resolve_uri(spec, search))
        return original(spec)

    def check_file(filename):
        if not trust and not safe.inside(filename, roots):
            raise safe.XacroRefused(f"the file '{filename}'", "is outside the xacro file's folder and the package "
                                    "search path", needle=Path(str(filename)).name)

    def parse(inp, filename=None, original=xacro.parse):
        if inp is None:   # an include: bounded like every input, and inside the allowed folders
            full = os.path.join(xacro.root_dir, filename)
            try:
                check_file(full)
            except safe.XacroRefused:
                xacro.filestack.pop()   # the line is looked for in the including file
                raise
            try:
                inp = files.read_text(full, "xacro", safe.MAX_INCLUDE_BYTES)
            except ValueError as e:
                xacro.filestack.pop()
                missing = not os.path.lexists(full)
                raise xacro.XacroException(str(e), exc=FileNotFoundError(str(e)) if missing else e) from None
        return original(inp, filename)

    def load_yaml(filename):
        import yaml

        for unit in xacro.ConstructUnits:
            yaml.SafeLoader.add_constructor(unit.value.tag, unit.constructor)
        filename = xacro.abs_filename_spec(filename)
        full = os.path.join(xacro.root_dir, filename)
        check_file(full)
        text = files.read_text(full, "YAML", safe.MAX_INCLUDE_BYTES)
        xacro.filestack.append(filename)
        try:
            return xacro.YamlListWrapper.wrap(yaml.safe_load(text))
        finally:
            xacro.filestack.pop()
            xacro.all_includes.append(filename)

    def eval_extension(s, original=xacro.eval_extension):
        safe.check_substitution(s)
        return original(s)

    calls = [0]

    def handle_macro_call(node, macros, symbols, original=xacro.handle_macro_call):
        calls[0] += 1
        if calls[0] > safe.MAX_MACRO_CALLS:
            raise safe.XacroRefused("macro calls", f"more than {safe.MAX_MACRO_CALLS} in one expansion")
        return original(node, macros, symbols)

    with _lock:
        saved = (subst._eval_find, subst._eval_dict.get("find"), xacro.abs_filename_spec, xacro.verbosity,
                 xacro.parse, xacro.safe_eval, xacro.eval_extension, xacro.handle_macro_call)
        subst._eval_find = find
        subst._eval_dict["find"] = find
        xacro.abs_filename_spec = abs_filename_spec
        xacro.parse = parse
        if not trust:
            xacro.safe_eval = safe.Evaluator(safe.allowed_functions(xacro, load_yaml), xacro.NameSpace,
                                             xacro.YamlDictWrapper)
            xacro.eval_extension = eval_extension
            xacro.handle_macro_call = handle_macro_call
        xacro.all_includes = []
        saved_filename = xacro.substitution_args_context.get("filename")
        xacro.substitution_args_context["filename"] = str(path)   # for $(dirname)
        try:
            xacro.init_stacks(str(path))
            doc = xacro.parse(top_text, str(path))
            xacro.process_doc(doc, mappings=table, verbosity=0)
            text = doc.toxml()
        except Exception as e:  # xacro's own errors: XacroException, XML errors, NameError, ...
            inner = getattr(e, "exc", None)
            while getattr(inner, "exc", None) is not None:
                inner = inner.exc
            refused = e if isinstance(e, safe.XacroRefused) else inner if isinstance(inner, safe.XacroRefused) else None
            where = xacro.filestack[-1] if xacro.filestack else None
            if refused is not None:
                seen = [str(where)] if where else []
                seen += [str(path)] + [str(f) for f in xacro.all_includes]
                found = safe.locate(refused.needle, [f for f in dict.fromkeys(seen) if safe.inside(f, roots)])
                at = f"'{found[0]}' line {found[1]}" if found else f"'{where or path}'"
                raise ValueError(f"xacro '{path}': refused at {at}: {refused.construct} {refused.why}; "
                                 f"{_TRUST_HINT}") from None
            if isinstance(e, ValueError) or isinstance(inner, ValueError):  # find(): a package not on the path
                raise ValueError(f"xacro '{path}': {inner if isinstance(inner, ValueError) else e}") from None
            inside = f" (in '{where}')" if where and Path(where) != path else ""
            raise ValueError(f"xacro '{path}' does not expand{inside}: {_xacro_message(e)}") from None
        finally:
            (subst._eval_find, found, xacro.abs_filename_spec, xacro.verbosity, xacro.parse, xacro.safe_eval,
             xacro.eval_extension, xacro.handle_macro_call) = saved
            if found is not None:
                subst._eval_dict["find"] = found
            xacro.substitution_args_context.pop("filename", None)
            if saved_filename is not None:
                xacro.substitution_args_context["filename"] = saved_filename
            xacro.init_stacks(None)
    undeclared = sorted(set(values) - table.declared)
    if undeclared:
        declared = ", ".join(sorted(table.declared)) or "none"
        raise ValueError(f"xacro_args: {', '.join(repr(u) for u in undeclared)} not declared by '{path}' "
                         f"(its <xacro:arg> names: {declared})")
    desc = Description(text, f"'{path}'")
    desc.notes += mesh_notes(text, search, path.parent)
    return desc


def _xacro_message(e: Exception) -> str:
    msg = str(e) or repr(e)
    exc = getattr(e, "exc", None)
    if exc is not None and str(exc) not in msg:
        msg += f": {exc}"
    return "; ".join(part.strip() for part in msg.splitlines() if part.strip())


def mesh_notes(xml: str, search: list[Path], base_dir: Path | None) -> list[str]:
    """A note for the mesh files of a URDF that cannot be found (kinematics does not need them)."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return []  # the URDF reader reports it with its line
    missing = []
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename")
        if not uri:
            continue
        try:
            found = resolve_uri(uri, search, base_dir=base_dir).is_file()
        except ValueError:
            found = False
        if not found and uri not in missing:
            missing.append(uri)
    if not missing:
        return []
    shown = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
    return [f"{len(missing)} mesh file(s) not found and ignored (kinematics does not need them): {shown}"]


def read(path: str | os.PathLike, xacro_args: Mapping[str, object] | None = None, package_path=None,
         trust_xacro: bool | None = None) -> Description:
    """The URDF text of a .urdf file, or of a .xacro file expanded with xacro_args (safely unless
    ``trust_xacro``: see :func:`expand_xacro`). Both are read like every input: a regular file of at
    most 16 MiB of UTF-8 text (ValueError naming the file otherwise).

    Its four parameters stay positional: vsplan.Robot.from_urdf (bindings/robot.cpp) calls it so."""
    p = Path(path)
    if p.suffix == ".xacro":
        desc = expand_xacro(p, xacro_args, package_path=package_path, trust_xacro=trust_xacro)
    else:
        if xacro_args:
            raise ValueError(f"xacro_args: given for '{p}', which is not a .xacro file")
        trusted(trust_xacro)   # its type checked
        desc = Description(files.read_text(p, "URDF", files.MAX_URDF_BYTES), f"'{p}'")
    for note in desc.notes:
        log.info("%s: %s", desc.source, note)
    return desc


# ---------------------------------------------------------------- chains

@dataclass
class Chain:
    """A serial chain of a URDF: from base_link through its movable joints to tip_link, the
    child of the last movable joint, with the fixed frames hanging below it (tool frames)."""
    base_link: str
    tip_link: str
    links: list[str]
    joints: list[tuple[str, str]]           # movable joints (name, type), base to tip
    tool_frames: list[str]                  # links fixed to tip_link (usable as tip_link)
    base_frames: list[str]                  # links fixed to the root before the first joint

    @property
    def dof(self) -> int:
        return len(self.joints)

    def as_dict(self) -> dict:
        return dict(base_link=self.base_link, tip_link=self.tip_link, dof=self.dof, links=self.links,
                    joints=[dict(name=n, type=t) for n, t in self.joints], tool_frames=self.tool_frames,
                    base_frames=self.base_frames)


def chains(xml: str, source: str = "<string>") -> list[Chain]:
    """The serial chains of URDF text: one per link that ends a run of movable joints (the
    child of a movable joint below which only fixed joints hang, or which branches). Exactly the
    chains :meth:`vsplan.Robot.from_urdf` builds: a joint it cannot model (floating, planar,
    mimic, a zero axis: :func:`refused_joints`) cuts the tree, and the chains are those above it and
    those starting at its child link. Iterative, in time about linear in the links."""
    return _chains(urdf_links(xml, source))[0]


def refused_joints(xml: str, *, source: str = "<string>") -> list[str]:
    """Why each joint that no chain may pass through is refused (the engine's words)."""
    return [r[4] for r in urdf_links(xml, source) if r[4]]


def _chains(rows) -> tuple[list[Chain], list[str]]:
    parent = {name: (par, joint, kind) for name, par, joint, kind, _ in rows}
    cut = {name for name, par, _, _, problem in rows if par and problem}
    children: dict[str, list[str]] = {}
    for name, par, _, _, _ in rows:
        if par and name not in cut:
            children.setdefault(par, []).append(name)
    # rows are depth first from the root (parents before children): reversed, children first.
    movable: dict[str, bool] = {}
    for name, *_ in reversed(rows):
        movable[name] = any(parent[c][2] != "fixed" or movable[c] for c in children.get(name, []))

    def fixed_below(link):
        out, stack = [], [c for c in reversed(children.get(link, [])) if parent[c][2] == "fixed"]
        while stack:
            c = stack.pop()
            out.append(c)
            stack.extend(g for g in reversed(children.get(c, [])) if parent[g][2] == "fixed")
        return out

    roots = [rows[0][0]] + [name for name, *_ in rows if name in cut]
    root_of: dict[str, str] = {}
    for name, par, *_ in rows:   # parents first: each link's subtree root
        root_of[name] = name if (not par or name in cut) else root_of[par]

    base_frames: dict[str, list[str]] = {}
    for root in roots:
        frames, link = [root], root
        while True:  # the root's fixed run, as long as it does not branch
            kids = children.get(link, [])
            if len(kids) != 1 or parent[kids[0]][2] != "fixed" or not movable[kids[0]]:
                break
            link = kids[0]
            frames.append(link)
        base_frames[root] = frames

    out = []
    for name, par, joint, kind, _ in rows:
        if not par or kind == "fixed" or name in cut:
            continue
        tool = fixed_below(name)
        # A chain ends here unless every child goes on through a single movable path.
        if movable[name] and not tool:
            continue
        root = root_of[name]
        path = [name]
        while path[-1] != root:
            path.append(parent[path[-1]][0])
        path.reverse()
        joints = [(parent[l][1], parent[l][2]) for l in path[1:] if parent[l][2] != "fixed"]
        out.append(Chain(root, name, path, joints, tool, list(base_frames[root])))
    out.sort(key=lambda c: roots.index(c.base_link))
    notes = [f"{r[4]}; no chain passes through it (listed: the chains above it and from its child link "
             f"'{r[0]}')" for r in rows if r[0] in cut]
    return out, notes


def describe(path: str | os.PathLike, xacro_args=None, *, package_path=None, trust_xacro: bool | None = None) -> dict:
    """What ``vsplan models --urdf FILE`` prints: the robot's name, its links and its chains
    (a .xacro expanded safely unless ``trust_xacro``)."""
    desc = read(path, xacro_args, package_path=package_path, trust_xacro=trust_xacro)
    rows = urdf_links(desc.xml, desc.source)
    found, refused = _chains(rows)
    try:
        name = ET.fromstring(desc.xml).get("name", "")
    except ET.ParseError:
        name = ""
    return dict(file=str(path), robot=name, links=len(rows),
                movable_joints=sum(1 for r in rows if r[3] not in ("", "fixed")),
                chains=[c.as_dict() for c in found], notes=desc.notes + refused)
