"""The documentation runs as written: every fenced python / sh / bash / shell / console block of
README.md and docs/**/*.md is executed as a user would type it, and the generated pages are current.

A page's blocks run in document order in one fresh interpreter (``sys.executable``) in a temporary
working directory: python blocks share one namespace, like a session typed in order; shell blocks run
with bash (``-e -o pipefail``) in the same directory, with the interpreter's bin directory first on
PATH so that ``vsplan`` and ``python`` are this installation's. A block that cannot run in a test is
marked on the line before its fence with ``<!-- docs-test: skip (the reason) -->``; the set of such
blocks is pinned below (SKIPPED), so a new skip is a deliberate edit of this file.

Other fences must say what they hold (toml, cpp, c, text, ...): an untagged fence is an error, so
nothing runnable hides in one."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
GENERATOR = ROOT / "scripts" / "gen_scenario_keys.py"
KEYS_PAGE = DOCS / "scenario_keys.md"

RUNNABLE = {"python": "python", "py": "python", "sh": "sh", "bash": "sh", "shell": "sh", "console": "console"}
INERT = {"toml", "cpp", "c", "text", "csv", "json", "cmake", "xml", "ini", "diff"}
SKIP = re.compile(r"<!--\s*docs-test:\s*skip\s*\((?P<why>[^)]+)\)\s*-->")
MARKER = re.compile(r"<!--\s*docs-test:")

# (page relative to the repository, the skipped block's first line of code): exactly these are skipped.
SKIPPED = {
    ("README.md", "scripts/demo"),          # the setup commands: they would build and recurse into this suite
    ("docs/cpp.md", "cmake -S cpp/examples/capture_controller -B build-example \\"),  # compiles; test_example.py runs it
    ("docs/map.md", "vsplan map map_paper"),   # the full map, and a Dask cluster
    ("docs/mujoco.md", "vsplan experiment"),   # 100 runs take minutes; the next block runs it through run_experiment
}

README_MAX_LINES = 250


@dataclass
class Block:
    page: Path
    line: int          # 1-based line of the opening fence
    lang: str          # the fence's info string's first word
    code: str
    skip: str | None   # the reason, for a marked block

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def pages() -> list[Path]:
    return [README] + sorted(DOCS.rglob("*.md"))


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of one page (top-level ``` fences, possibly indented in a list)."""
    out: list[Block] = []
    lines = page.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^(\s*)(`{3,})(.*)$", lines[i])
        if not m:
            i += 1
            continue
        indent, fence, info = m.group(1), m.group(2), m.group(3).strip()
        start = i
        body = []
        i += 1
        while i < len(lines) and not re.match(rf"^\s*{fence}\s*$", lines[i]):
            body.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i])
            i += 1
        if i >= len(lines):
            raise AssertionError(f"{page.relative_to(ROOT)}:{start + 1}: a fence that is never closed")
        i += 1
        prev = next((lines[j] for j in range(start - 1, -1, -1) if lines[j].strip()), "")
        sk = SKIP.search(prev)
        if MARKER.search(prev) and not sk:
            raise AssertionError(f"{page.relative_to(ROOT)}:{start}: a docs-test marker without a reason in "
                                 f"parentheses: {prev.strip()}")
        out.append(Block(page, start + 1, info.split()[0] if info else "", "\n".join(body) + "\n",
                         sk.group("why").strip() if sk else None))
    return out


def all_blocks() -> list[Block]:
    return [b for p in pages() for b in blocks(p)]


def _first_line(b: Block) -> str:
    """The block's first command, without its comment: how SKIPPED names a block."""
    return next((ln.split(" #")[0].strip() for ln in b.code.splitlines() if ln.strip()), "")


# ------------------------------------------------------------------------------------------
# The runner: one interpreter per page, the blocks in order.

DRIVER = r'''
import json, os, subprocess, sys, time, traceback
blocks = json.loads(sys.stdin.read())
ns = {"__name__": "__main__"}
for b in blocks:
    print(f"\n>>> {b['where']} ({b['lang']})", flush=True)
    t0 = time.monotonic()
    if b["lang"] == "python":
        try:
            # Padded so that a traceback's line numbers are the page's.
            exec(compile("\n" * b["line"] + b["code"], b["page"], "exec"), ns)
        except BaseException:
            traceback.print_exc()
            print(f"<<< FAILED {b['where']}", flush=True)
            sys.exit(1)
        sys.stdout.flush(); sys.stderr.flush()
    else:
        code = b["code"]
        if b["lang"] == "console":   # the lines after "$ " are the commands; the rest is output
            code = "\n".join(ln[2:] for ln in code.splitlines() if ln.startswith("$ ")) + "\n"
        sys.stdout.flush(); sys.stderr.flush()
        r = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", code], stdin=subprocess.DEVNULL)
        if r.returncode != 0:
            print(f"<<< FAILED {b['where']}: exit status {r.returncode}", flush=True)
            sys.exit(1)
    print(f"<<< {b['where']}: {time.monotonic() - t0:.1f} s", flush=True)
'''


def _bin_dir(tmp: Path) -> Path:
    """The interpreter's bin directory, or a shim for ``vsplan`` = ``python -m vsplan``."""
    bin_dir = Path(sys.executable).parent
    if (bin_dir / "vsplan").exists() and (bin_dir / "python").exists():
        return bin_dir
    shim = tmp / ".bin"
    shim.mkdir(exist_ok=True)
    (shim / "vsplan").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m vsplan "$@"\n')
    (shim / "python").write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    for f in shim.iterdir():
        f.chmod(0o755)
    return shim


def _page_id(p: Path) -> str:
    return str(p.relative_to(ROOT))


RUN_PAGES = [p for p in pages() if any(b.lang in RUNNABLE and b.skip is None for b in blocks(p))]


def _run_page(page: Path, tmp: Path) -> tuple[int, str, float]:
    """Runs one page's blocks in order in a fresh interpreter in `tmp`: (exit status, output, seconds)."""
    todo = [dict(where=b.where, page=_page_id(b.page), line=b.line, lang=RUNNABLE[b.lang], code=b.code)
            for b in blocks(page) if b.lang in RUNNABLE and b.skip is None]
    bin_dir = _bin_dir(tmp)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST", "COV_"))}
    env.update(PATH=f"{bin_dir}{os.pathsep}{env.get('PATH', '')}", MPLBACKEND="Agg", PYTHONHASHSEED="0")
    driver = tmp / ".docs_driver.py"
    driver.write_text(DRIVER)
    t0 = time.monotonic()
    try:
        p = subprocess.run([sys.executable, str(driver)], input=json.dumps(todo), text=True, cwd=tmp,
                           env=env, capture_output=True, timeout=600)
        return p.returncode, p.stdout + "\n" + p.stderr, time.monotonic() - t0
    except subprocess.TimeoutExpired as e:
        return -1, f"timed out after {e.timeout} s\n{e.stdout or ''}\n{e.stderr or ''}", time.monotonic() - t0


@pytest.fixture(scope="session")
def page_runs(request, tmp_path_factory):
    """The selected pages, run two at a time (VSPLAN_DOCS_JOBS sets how many): page -> future."""
    from concurrent.futures import ThreadPoolExecutor

    selected = [item.callspec.params["page"] for item in request.session.items
                if getattr(item, "originalname", "") == "test_page_runs_as_written"]
    jobs = max(1, int(os.environ.get("VSPLAN_DOCS_JOBS", "2")))
    pool = ThreadPoolExecutor(max_workers=jobs)
    # The slowest pages first, so that the two lanes end together.
    selected.sort(key=lambda p: -sum(len(b.code) for b in blocks(p) if b.lang in RUNNABLE))
    runs = {p: pool.submit(_run_page, p, tmp_path_factory.mktemp(p.stem)) for p in selected}
    yield runs
    pool.shutdown(wait=True, cancel_futures=True)


@pytest.mark.parametrize("page", RUN_PAGES, ids=_page_id)
def test_page_runs_as_written(page, page_runs, tmp_path):
    if page in page_runs:
        status, out, took = page_runs[page].result()
    else:   # not collected through the session (e.g. called directly)
        status, out, took = _run_page(page, tmp_path)
    if os.environ.get("VSPLAN_DOCS_SHOW"):   # VSPLAN_DOCS_SHOW=1 pytest -s: every block's output and time
        print(out)
    if status != 0:
        failed = re.findall(r"<<< FAILED (\S+)", out)
        where = failed[0] if failed else _page_id(page)
        pytest.fail(f"{where}: the block fails as written (exit {status}, {took:.0f} s); output:\n"
                    f"{textwrap.indent(out[-6000:], '    ')}", pytrace=False)


# ------------------------------------------------------------------------------------------
# What may be skipped, and the fences


def test_only_the_pinned_blocks_are_skipped():
    got = {(_page_id(b.page), _first_line(b)) for b in all_blocks() if b.skip is not None}
    assert got == SKIPPED, (f"skipped blocks changed: now {sorted(got)}; a skip needs a reason and an "
                            f"entry in SKIPPED (tests/python/test_docs.py)")


def test_every_fence_says_what_it_holds():
    bad = [f"{b.where}: ```{b.lang}" for b in all_blocks() if b.lang not in RUNNABLE and b.lang not in INERT]
    assert not bad, "fences without a known language (python, sh, toml, cpp, text, ...):\n" + "\n".join(bad)


def test_toml_fragments_that_say_so_are_valid_toml():
    for b in all_blocks():
        if b.lang == "toml":
            try:
                tomllib.loads(b.code)
            except tomllib.TOMLDecodeError as e:
                pytest.fail(f"{b.where}: not TOML: {e}")


# ------------------------------------------------------------------------------------------
# The README is a door


def test_readme_is_short_and_starts_with_the_two_commands():
    text = README.read_text(encoding="utf-8")
    n = len(text.splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}): move detail to docs/"
    first = blocks(README)[0]
    assert first.code.split() == ["scripts/demo", "scripts/test"], f"README's first block: {first.code!r}"
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^scripts/test$", ci, re.M), ".ci/run must call the README's test command, scripts/test"


def _links(page: Path) -> list[str]:
    text = page.read_text(encoding="utf-8")
    return re.findall(r"\]\(([^)\s]+)\)", text)


def test_relative_links_resolve():
    bad = []
    for page in pages():
        for link in _links(page):
            if re.match(r"^[a-z]+:", link) or link.startswith("#"):
                continue
            target = (page.parent / link.split("#")[0]).resolve()
            if not target.exists():
                bad.append(f"{_page_id(page)}: {link}")
    assert not bad, "links to nothing:\n" + "\n".join(bad)


def test_the_readme_and_the_index_link_every_page():
    every = {p.resolve() for p in DOCS.rglob("*.md")}
    for door in (README, DOCS / "index.md"):
        linked = {(door.parent / ln.split("#")[0]).resolve() for ln in _links(door)}
        missing = sorted(str(p.relative_to(ROOT)) for p in every - linked - {door.resolve()})
        assert not missing, f"{_page_id(door)} does not link: {missing}"


def test_layout_lists_every_module_and_source():
    layout = (DOCS / "layout.md").read_text(encoding="utf-8")
    names = [f"python/vsplan/{p.name}" for p in (ROOT / "python" / "vsplan").glob("*.py")]
    names += [f"cpp/src/{p.name}" for p in (ROOT / "cpp" / "src").glob("*.[ch]pp")]
    names += [f"cpp/src/detail/{p.name}" for p in (ROOT / "cpp" / "src" / "detail").glob("*.[ch]pp")]
    names += [f"cpp/include/vsplan/{p.name}" for p in (ROOT / "cpp" / "include" / "vsplan").glob("*.h*")]
    missing = sorted(n for n in names if not re.search(rf"[`/]{re.escape(Path(n).name)}`", layout))
    assert not missing, f"docs/layout.md does not list: {missing}"
    listed = set(re.findall(r"[`/]([A-Za-z0-9_]+\.(?:py|cpp|hpp|h|pyi))`", layout))
    stale = sorted(n for n in listed if not any(Path(m).name == n for m in names)
                   and not list(ROOT.glob(f"**/{n}")))
    assert not stale, f"docs/layout.md lists files that do not exist: {stale}"


# ------------------------------------------------------------------------------------------
# The generated scenario-key reference


def test_scenario_key_reference_is_current():
    p = subprocess.run([sys.executable, str(GENERATOR), "--stdout"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert KEYS_PAGE.read_text(encoding="utf-8") == p.stdout, (
        "docs/scenario_keys.md is out of date with python/vsplan/data/scenario_schema.toml: "
        "regenerate it with `python scripts/gen_scenario_keys.py` (the installed package's python)")


def test_scenario_key_reference_names_every_key():
    schema = tomllib.loads((ROOT / "python" / "vsplan" / "data" / "scenario_schema.toml").read_text())
    text = KEYS_PAGE.read_text(encoding="utf-8")
    missing = [e["key"] for e in schema["key"] if f"`{e['key']}`" not in text]
    assert not missing, missing
