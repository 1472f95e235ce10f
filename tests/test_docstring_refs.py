"""Every reference a docstring or a page makes resolves: a move cannot leave one stale.

In the docstrings of every module of the orchestrator and the FMU-side packages: each Sphinx
role ``:mod:``, ``:func:``, ``:class:``, ``:meth:``, ``:data:``, ``:attr:``, ``:exc:`` (with ``~``,
an explicit title ``<target>``, and leading dots resolved against the module's package, then the
module itself), each dotted name of the project in double backticks (``orchestrator.cosim``), and
each path of the repository (``orchestrator/cosim/prepare.py``, ``docs/timing.md``, globs too).
In ``README.md``, ``CONTRIBUTING.md`` and ``docs/*.md`` (without their HTML comments): each repository path and each
dotted name of the project in backticks (not in ``CHANGELOG.md``: a history names what was). The
checker itself is tested on a small package made stale on purpose.
"""

from __future__ import annotations

import ast
import importlib
import re
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("orchestrator", "plant_fmu", "controller_fmu", "fmu_glue")
#: The top folders of the repository a path may start with.
TOP = ("orchestrator", "plant_fmu", "controller_fmu", "fmu_glue", "docs", "tests", "bench", "examples", "fmus")

#: Where setup.py installs folders of the repository inside the wheel: such a path resolves when its source does.
INSTALLED_AS = {"orchestrator/fmus": "fmus", "orchestrator/examples": "examples"}

ROLE = re.compile(r":(mod|func|class|meth|data|attr|exc):`([^`]+)`")
LITERAL = re.compile(r"``([A-Za-z_][\w.]*)``")
CODE = re.compile(r"(?<!`)`([A-Za-z_][\w.]*)`(?!`)")


def _paths_pattern(top: tuple[str, ...]) -> re.Pattern:
    return re.compile(r"(?<![\w./~-])((?:" + "|".join(map(re.escape, top)) + r")/[\w./*+%-]*)")


def modules(root: Path, packages: tuple[str, ...]) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` of ``packages`` (no ``__main__``)."""
    out = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).with_suffix("")
            if rel.name == "__main__":
                continue
            out[".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)] = f
    return out


def docstrings(path: Path) -> list[tuple[int, str | None, str]]:
    """``(line, enclosing class or None, text)`` of the module's, every class's and every function's docstring."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []

    def visit(node, cls):
        doc = ast.get_docstring(node, clean=False) if isinstance(
            node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) else None
        if doc:
            out.append((getattr(node, "lineno", 1), node.name if isinstance(node, ast.ClassDef) else cls, doc))
        for child in ast.iter_child_nodes(node):
            visit(child, node.name if isinstance(node, ast.ClassDef) else cls)

    visit(tree, None)
    return out


def _resolve_dotted(name: str) -> bool:
    """Whether ``a.b.c`` is a module, or an attribute (chain) of the longest module prefix."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        except Exception:  # noqa: BLE001 - a module that fails on import does not resolve
            return False
        for attr in parts[i:]:
            if hasattr(obj, attr):
                obj = getattr(obj, attr)
                continue
            ann = getattr(obj, "__dataclass_fields__", {}) or getattr(obj, "__annotations__", {})
            if attr in ann or (isinstance(obj, type) and _assigns(obj, attr)):  # a field or an instance attribute
                obj = None
                continue
            return False
        return True
    return False


def _assigns(cls: type, attr: str) -> bool:
    """Whether a method of ``cls`` assigns ``self.<attr>`` (an instance attribute without a class-level value)."""
    import inspect

    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return False
    return re.search(rf"self\.{re.escape(attr)}\s*(:[^=]+)?=[^=]", source) is not None


def resolves(target: str, module: str, is_package: bool, cls: str | None) -> bool:
    """Whether the role target ``target`` in a docstring of ``module`` (in class ``cls``) names something."""
    target = target.strip()
    if "<" in target and target.endswith(">"):
        target = target[target.index("<") + 1:-1]
    target = target.lstrip("~").rstrip("()")
    package = module if is_package else module.rpartition(".")[0]
    if target.startswith("."):
        rest = target.lstrip(".")
        up = len(target) - len(rest) - 1
        base = package.split(".")[: len(package.split(".")) - up] if up else package.split(".")
        return any(_resolve_dotted(c) for c in (".".join([*base, rest]), f"{module}.{rest}"))
    candidates = [target, f"{module}.{target}", f"{package}.{target}"]
    if cls is not None:
        candidates.insert(0, f"{module}.{cls}.{target}")
    return any(_resolve_dotted(c) for c in candidates)


def stale_references(root: Path, packages: tuple[str, ...], pages: list[Path] = (), top: tuple[str, ...] = TOP
                     ) -> list[str]:
    """Every reference that does not resolve, one line each: ``file:line: role target``."""
    paths = _paths_pattern(top)
    own = tuple(f"{p}." for p in packages)
    out = []

    def path_ok(text: str) -> bool:
        for installed, source in INSTALLED_AS.items():
            if text == installed or text.startswith(installed + "/"):
                text = source + text[len(installed):]
        if any(c in text for c in "*?["):
            return any(root.glob(text))
        return (root / text).exists()

    for module, file in modules(root, packages).items():
        rel = file.relative_to(root)
        for line, cls, doc in docstrings(file):
            for role, target in ROLE.findall(doc):
                if not resolves(target, module, file.name == "__init__.py", cls):
                    out.append(f"{rel}:{line}: :{role}:`{target}`")
            for name in LITERAL.findall(doc):
                if name.startswith(own) and not _resolve_dotted(name):
                    out.append(f"{rel}:{line}: ``{name}``")
            for p in (m.rstrip(".,;:)") for m in paths.findall(doc)):
                if not path_ok(p):
                    out.append(f"{rel}:{line}: path {p}")
    for page in pages:
        text = re.sub(r"<!--.*?-->", "", page.read_text(encoding="utf-8"), flags=re.S)
        for p in (m.rstrip(".,;:)") for m in paths.findall(text)):
            if not path_ok(p):
                out.append(f"{page.relative_to(root)}: path {p}")
        for name in CODE.findall(text) + LITERAL.findall(text):
            if name.startswith(own) and not _resolve_dotted(name):
                out.append(f"{page.relative_to(root)}: `{name}`")
    return out


def test_every_docstring_and_page_reference_resolves():
    pages = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]
    stale = stale_references(ROOT, PACKAGES, pages)
    assert not stale, "stale references:\n" + "\n".join(stale)


def test_the_checker_catches_a_reference_made_stale(tmp_path, monkeypatch):
    pkg = tmp_path / "stalepkg_docref"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""The package: :mod:`.core`, :mod:`.sub.leaf`, ``stalepkg_docref.core``."""\n')
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "leaf.py").write_text('"""A leaf: :func:`..core.run` and :mod:`~stalepkg_docref.core`."""\n')
    (pkg / "data.txt").write_text("x")
    (pkg / "core.py").write_text(textwrap.dedent('''
        """The core: :func:`run`, :class:`Thing`, :meth:`Thing.go`, :data:`LIMIT`, ``stalepkg_docref/data.txt``."""
        LIMIT = 3


        def run():
            """Runs; see :func:`.helper` and :func:`stalepkg_docref.sub.leaf.gone` and stalepkg_docref/nope.txt."""


        class Thing:
            """A thing: :meth:`go`, :attr:`size`; :class:`~stalepkg_docref.core.Other`."""

            size: int

            def go(self):
                """Goes (:meth:`stop`)."""
    '''))
    page = tmp_path / "page.md"
    page.write_text("See `stalepkg_docref.core.run`, `stalepkg_docref.core.walk` and stalepkg_docref/data.txt, "
                    "stalepkg_docref/*.txt, stalepkg_docref/none/*.txt.\n<!-- stalepkg_docref/hidden.txt -->\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    stale = stale_references(tmp_path, ("stalepkg_docref",), [page], top=("stalepkg_docref",))
    assert sorted(stale) == sorted([
        "stalepkg_docref/core.py:6: :func:`.helper`",
        "stalepkg_docref/core.py:6: :func:`stalepkg_docref.sub.leaf.gone`",
        "stalepkg_docref/core.py:6: path stalepkg_docref/nope.txt",
        "stalepkg_docref/core.py:10: :class:`~stalepkg_docref.core.Other`",
        "stalepkg_docref/core.py:15: :meth:`stop`",
        "page.md: path stalepkg_docref/none/*.txt",
        "page.md: `stalepkg_docref.core.walk`",
    ]), stale


@pytest.mark.parametrize("target, module, is_package, cls, ok", [
    (".system", "orchestrator.cosim.master", False, None, True),
    (".ssp_reader", "orchestrator.cosim.master", False, None, False),
    ("~orchestrator.cosim.prepare.PreparedRun", "orchestrator", True, None, True),
    ("run <orchestrator.cosim.prepare.PreparedRun.run>", "orchestrator", True, None, True),
    ("columns", "orchestrator.cosim.prepare", False, "PreparedRun", True),
])
def test_role_targets_resolve_as_sphinx_would(target, module, is_package, cls, ok):
    assert resolves(target, module, is_package, cls) is ok
