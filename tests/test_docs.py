"""Docs that run: every code block of ``README.md`` and ``docs/*.md`` marked runnable is run as a user
would run it, and every relative link points at a file (and heading) that exists.

Markers are HTML comments (GitHub shows nothing of them), each on a line of its own right before the
fenced block it marks:

``<!-- runnable -->``
    Run the block: a ``bash`` (or ``sh``) block with ``bash -euo pipefail``, a ``python`` block in a
    fresh interpreter; it must exit 0. ``<!-- runnable slow -->`` also marks its test ``slow``.
``<!-- file: PATH -->``
    The block is a file that the next runnable block of the same page uses: it is written to ``PATH``
    in that block's folder before it runs.
``<!-- output -->``
    The block is what the runnable block just before it prints: each non-blank line of it must appear
    in that block's output (stdout and stderr).

Each runnable block runs in a temporary folder of its own that holds what a checkout's root offers a
command typed there (``fmus/``, a link to the checkout's; ``examples/``, a copy), with this
interpreter's ``bin`` folder (the checkout's venv) first on ``PATH`` and ``SUSPENSION_DOCS_STOP`` set
to :data:`DOCS_STOP`: the blocks give stop times as ``"${SUSPENSION_DOCS_STOP:-60}"`` (Python:
``os.environ.get("SUSPENSION_DOCS_STOP", 60)``), so a user who copies them runs the full time and
this test a short one. The README's two top commands are not marked: they install (the first is run
by ``tests/test_installed.py``, the second is ``.ci/run``).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: Stop time (s) the runnable blocks get through ``SUSPENSION_DOCS_STOP``.
DOCS_STOP = "1"
#: Seconds one block may take before it counts as failed (hung).
TIMEOUT = 600
LANGUAGES = {"bash": "bash", "sh": "bash", "python": "python"}
_FENCE = re.compile(r"^(?P<indent> *)(?P<fence>`{3,}|~{3,})(?P<info>.*)$")
_MARKER = re.compile(r"^ *<!--\s*(?P<body>.*?)\s*-->\s*$")


def pages(root: Path = ROOT) -> list[Path]:
    """The documentation: the README and every chapter in ``docs/``."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


@dataclass
class Block:
    """One fenced code block and what its markers say about it."""

    path: Path
    line: int  #: 1-based line of the opening fence
    lang: str
    code: str
    runnable: bool = False
    slow: bool = False
    file: str | None = None  #: for a ``file:`` block, its path in the folder of the block that uses it
    files: dict[str, str] = field(default_factory=dict)  #: files written before this block runs
    expected: list[str] = field(default_factory=list)  #: lines its output must contain

    def where(self, root: Path = ROOT) -> str:
        try:
            name = self.path.relative_to(root)
        except ValueError:
            name = self.path
        return f"{name}:{self.line}"


def extract_blocks(path: Path) -> list[Block]:
    """Every fenced block of one Markdown file, with its markers applied.

    Raises
    ------
    ValueError
        A marker that is not followed by a fence, an unknown marker, an unterminated fence, a
        runnable block of a language that cannot run, a ``file:`` block no runnable block follows,
        an ``output`` block with no runnable block before it: each naming the file and line.
    """
    lines = path.read_text(encoding="utf-8").split("\n")
    blocks: list[Block] = []
    pending: list[tuple[int, str]] = []  # markers waiting for their fence
    i = 0
    while i < len(lines):
        marker = _MARKER.match(lines[i])
        if marker and re.match(r"(runnable|output)\b|file:", marker.group("body")):
            pending.append((i + 1, marker.group("body")))
            i += 1
            continue
        fence = _FENCE.match(lines[i])
        if not fence:
            if pending and lines[i].strip():
                raise ValueError(f"{path}:{pending[0][0]}: marker '{pending[0][1]}' is not followed by a code block")
            i += 1
            continue
        start, indent, close = i, len(fence.group("indent")), fence.group("fence")
        i += 1
        body = []
        while i < len(lines) and not re.match(rf"^ {{0,{indent + 3}}}{re.escape(close[0])}{{{len(close)},}}\s*$",
                                              lines[i]):
            body.append(lines[i][indent:] if lines[i][:indent].strip() == "" else lines[i].lstrip())
            i += 1
        if i == len(lines):
            raise ValueError(f"{path}:{start + 1}: code block is not closed")
        i += 1
        block = Block(path, start + 1, fence.group("info").strip().split(" ")[0], "\n".join(body) + "\n")
        for at, body_text in pending:
            words = body_text.split()
            if words[0] == "runnable" and set(words[1:]) <= {"slow"}:
                if block.lang not in LANGUAGES:
                    raise ValueError(f"{path}:{at}: a runnable block must be one of {sorted(LANGUAGES)}, "
                                     f"not '{block.lang}'")
                block.runnable, block.slow = True, "slow" in words
            elif words[0] == "file:" and len(words) == 2:
                block.file = words[1]
            elif words == ["output"]:
                if not blocks or not blocks[-1].runnable:
                    raise ValueError(f"{path}:{at}: an output block must follow a runnable block")
                blocks[-1].expected += [x.strip() for x in block.code.splitlines() if x.strip()]
            else:
                raise ValueError(f"{path}:{at}: unknown marker '{body_text}'")
        pending = []
        blocks.append(block)
    if pending:
        raise ValueError(f"{path}:{pending[0][0]}: marker '{pending[0][1]}' is not followed by a code block")
    files: dict[str, str] = {}
    for block in blocks:
        if block.file:
            files[block.file] = block.code
        elif block.runnable:
            block.files, files = files, {}
    if files:
        raise ValueError(f"{path}: file block(s) {sorted(files)} with no runnable block after them")
    return blocks


def runnable_blocks(paths: list[Path] | None = None) -> list[Block]:
    """The runnable blocks of the documentation, in page order."""
    return [b for p in (paths or pages()) for b in extract_blocks(p) if b.runnable]


@dataclass
class Outcome:
    """What running one block gave."""

    block: Block
    returncode: int
    output: str
    missing: list[str]

    @property
    def ok(self) -> bool:
        return self.returncode == 0 and not self.missing

    def report(self) -> str:
        why = f"exited {self.returncode}" if self.returncode else f"printed none of {self.missing}"
        return (f"{self.block.where()}: the {self.block.lang} block {why}\n"
                f"--- block\n{self.block.code}--- output (last 4000 characters)\n{self.output[-4000:]}")


def docs_environment() -> dict[str, str]:
    """The environment of a block: the checkout's venv first on PATH, a short stop time, no leaks of this run."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PYTEST_", "COV_")) and k not in ("SUSPENSION_FMU_DIR", "PYTHONPATH")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.update(SUSPENSION_DOCS_STOP=DOCS_STOP, MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    return env


def run_block(block: Block, folder: Path, root: Path = ROOT) -> Outcome:
    """Run ``block`` in ``folder`` (created), laid out like a checkout's root, and collect its output."""
    folder.mkdir(parents=True, exist_ok=True)
    if (root / "fmus").is_dir():
        (folder / "fmus").symlink_to(root / "fmus", target_is_directory=True)
    if (root / "examples").is_dir():
        shutil.copytree(root / "examples", folder / "examples")
    for name, text in block.files.items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    script = folder / (".docs_block.py" if block.lang == "python" else ".docs_block.sh")
    script.write_text(block.code, encoding="utf-8")
    cmd = [sys.executable, script.name] if block.lang == "python" else ["bash", "-euo", "pipefail", script.name]
    try:
        proc = subprocess.run(cmd, cwd=folder, env=docs_environment(), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, timeout=TIMEOUT)
        returncode, output = proc.returncode, proc.stdout
    except subprocess.TimeoutExpired as e:
        out = e.stdout or ""
        returncode, output = -9, (out if isinstance(out, str) else out.decode(errors="replace")) + \
            f"\n(stopped after {TIMEOUT} s)"
    missing = [x for x in block.expected if x not in output]
    return Outcome(block, returncode, output, missing)


def _block_params():
    params = []
    for block in runnable_blocks():
        marks = [pytest.mark.slow] if block.slow else []
        params.append(pytest.param(block, id=block.where(), marks=marks))
    return params


@pytest.mark.parametrize("block", _block_params())
def test_runnable_block_runs(block, tmp_path):
    outcome = run_block(block, tmp_path / "run")
    assert outcome.ok, outcome.report()


# --- the runner itself: it must see a broken block --------------------------------------------------

FIXTURE = """\
# A page

<!-- runnable -->
```bash
echo "all fine"
```

<!-- output -->
```text
all fine
```

<!-- runnable -->
```bash
echo "before the mistake"
suspension no-such-command
echo "never here"
```

Not marked, never run:

```bash
exit 3
```

<!-- file: data/x.txt -->
```text
42
```

<!-- runnable -->
```python
from pathlib import Path
assert Path("data/x.txt").read_text().strip() == "41"
```

<!-- runnable -->
```bash
echo "something else"
```

<!-- output -->
```text
the promised line
```
"""


def test_the_runner_reports_a_broken_block_by_file_and_line(tmp_path):
    page = tmp_path / "broken.md"
    page.write_text(FIXTURE, encoding="utf-8")
    blocks = runnable_blocks([page])
    assert [b.line for b in blocks] == [4, 14, 32, 38]  # the unmarked `exit 3` block is not among them
    assert blocks[2].files == {"data/x.txt": "42\n"}
    outcomes = [run_block(b, tmp_path / f"run{n}", root=tmp_path) for n, b in enumerate(blocks)]
    assert [o.ok for o in outcomes] == [True, False, False, False]
    broken = outcomes[1]
    assert broken.returncode == 2  # bash -e stopped at the failing command (argparse's exit status)
    assert "before the mistake" in broken.output and "never here" not in broken.output
    assert broken.report().startswith(f"{page}:14: the bash block exited 2")
    assert outcomes[2].report().startswith(f"{page}:32: the python block exited 1")
    assert "AssertionError" in outcomes[2].output
    assert outcomes[3].returncode == 0 and outcomes[3].missing == ["the promised line"]
    assert outcomes[3].report().startswith(f"{page}:38: the bash block printed none of ['the promised line']")


@pytest.mark.parametrize("text, message", [
    ("<!-- runnable -->\nplain text\n", "marker 'runnable' is not followed by a code block"),
    ("<!-- runnable -->\n```json\n{}\n```\n", "a runnable block must be one of"),
    ("<!-- runnable fast -->\n```bash\ntrue\n```\n", "unknown marker 'runnable fast'"),
    ("<!-- output -->\n```text\nx\n```\n", "an output block must follow a runnable block"),
    ("<!-- file: a.txt -->\n```text\nx\n```\n", "file block(s) ['a.txt'] with no runnable block after them"),
    ("text\n\n<!-- runnable -->\n```bash\ntrue\n", "broken.md:4: code block is not closed"),
])
def test_a_misplaced_or_unknown_marker_is_an_error(tmp_path, text, message):
    page = tmp_path / "broken.md"
    page.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=re.escape(message)):
        extract_blocks(page)


def test_the_documentation_has_runnable_blocks_on_its_pages():
    """Not vacuous: the README and most chapters carry blocks that run."""
    blocks = runnable_blocks()
    assert any(b.path.name == "README.md" for b in blocks)
    assert len({b.path for b in blocks}) >= 6, sorted({b.path.name for b in blocks})


# --- the README's own promises --------------------------------------------------------------------

def _fenced(path: Path) -> list[Block]:
    return extract_blocks(path)


def test_the_readmes_two_commands_open_it_and_ci_runs_the_second():
    readme = _fenced(ROOT / "README.md")
    first, second = readme[0], readme[1]
    assert first.code.strip() == "python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/suspension report"
    assert second.code.strip() == \
        'python3 -m venv .venv && .venv/bin/pip install -e ".[test]" && .venv/bin/python -m pytest'
    assert not first.runnable and not second.runnable
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()
    assert ci[-1] == second.code.strip()
    assert first.line < 20 and second.line < 20


def test_the_readme_is_a_front_door_that_links_every_chapter():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert text.count("\n") <= 250
    chapters = sorted((ROOT / "docs").glob("*.md"))
    assert chapters
    for chapter in chapters:
        assert f"](docs/{chapter.name})" in text, f"README.md does not link docs/{chapter.name}"


# --- links ----------------------------------------------------------------------------------------

_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def _prose(text: str) -> str:
    """The text with code blocks and code spans blanked (their brackets are no links), lines kept."""
    out, fence = [], None
    for line in text.split("\n"):
        m = _FENCE.match(line)
        if fence is None and m:
            fence = m.group("fence")
            out.append("")
        elif fence is not None:
            if line.strip().startswith(fence) and not line.strip().strip(fence[0]):
                fence = None
            out.append("")
        else:
            out.append(re.sub(r"(`+).+?\1", lambda s: " " * len(s.group(0)), line))
    return "\n".join(out)


def github_anchors(path: Path) -> set[str]:
    """The anchors GitHub gives the headings of a Markdown file."""
    seen: dict[str, int] = {}
    anchors = set()
    for line in _prose(path.read_text(encoding="utf-8")).split("\n"):
        m = re.match(r"^#{1,6} +(.*?) *#* *$", line)
        if not m:
            continue
        raw = re.sub(r"[*_`]", "", re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", m.group(1)))
        slug = "".join(c for c in raw.lower() if c in " -_" or unicodedata.category(c)[0] in "LN")
        slug = slug.replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        anchors.add(slug if n == 0 else f"{slug}-{n}")
    return anchors


def relative_links(path: Path) -> list[tuple[int, str]]:
    """(line, target) of every link and image of a Markdown file that is not a URL."""
    text = _prose(path.read_text(encoding="utf-8"))
    links = []
    for m in _LINK.finditer(text):
        target = m.group(1)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:, ...
            continue
        links.append((text.count("\n", 0, m.start()) + 1, target))
    return links


def broken_links(path: Path) -> list[str]:
    problems = []
    for line, target in relative_links(path):
        name, _, anchor = target.partition("#")
        dest = (path.parent / name).resolve() if name else path
        if not dest.exists():
            problems.append(f"{path.name}:{line}: {target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in github_anchors(dest):
            problems.append(f"{path.name}:{line}: {target}: no heading '{anchor}' in {dest.name}")
    return problems


@pytest.mark.parametrize("page", [*pages(), *sorted(ROOT.glob("examples/*/README.md"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_points_at_a_file_that_exists(page):
    assert relative_links(page) or page.name != "README.md"
    assert broken_links(page) == []


def test_the_link_check_sees_a_broken_link(tmp_path):
    (tmp_path / "there.md").write_text("# Which runtime\n\n## The master's compiled loop\n", encoding="utf-8")
    page = tmp_path / "page.md"
    page.write_text("[a](there.md) [b](gone.md)\n`[c](inline-code.md)`\n"
                    "[d](there.md#which-runtime) [e](there.md#the-masters-compiled-loop)\n"
                    "![f](missing.png) [g](https://example.org/x) [h](there.md#no-such-heading)\n"
                    "```\n[i](in-a-code-block.md)\n```\n", encoding="utf-8")
    assert broken_links(page) == ["page.md:1: gone.md: no such file", "page.md:4: missing.png: no such file",
                                  "page.md:4: there.md#no-such-heading: no heading 'no-such-heading' in there.md"]
