"""The worked examples: ``suspension example`` lists them, ``suspension example NAME DIR`` copies one out.

The examples ship with the package (``orchestrator/examples/<name>/`` in a wheel; ``examples/`` of a
checkout), so that a user who installed with pip has the files the documentation builds from.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from plant_fmu.errors import InputError

#: What each example is, for the list.
EXAMPLES = {
    "own-controller": "a controller of your own: a skyhook in C and one in pythonfmu, their maps, the build "
                      "(docs/own-controller.md)",
    "user-checks": "pytest checks of your own FMUs: scenario files, a reference CSV, a test module "
                   "(docs/pytest-plugin.md)",
    "notebook": "a Jupyter notebook: est-P1 with a heavier chassis, three controllers on two roads, their KPIs "
                "with units and plots (docs/python.md)",
}
#: What a build or a run leaves in an example folder: not copied.
SKIP = ("build", "__pycache__", "results", ".pytest_cache", ".ipynb_checkpoints")


def example_root() -> Path:
    """The folder holding the examples: the installed package's ``orchestrator/examples``, else the checkout's."""
    installed = Path(__file__).resolve().parents[1] / "examples"
    if installed.is_dir():
        return installed
    return Path(__file__).resolve().parents[2] / "examples"


def example_files(name: str) -> tuple[Path, list[Path]]:
    """The folder of example ``name`` and its files (relative), what a build left there excepted."""
    if name not in EXAMPLES:
        raise InputError(f"example {name!r}: unknown; the examples: {', '.join(EXAMPLES)}")
    folder = example_root() / name
    if not folder.is_dir():
        raise InputError(f"example {name!r}: not found in {example_root()} (an installation without its examples)")
    files = sorted(p.relative_to(folder) for p in folder.rglob("*")
                   if p.is_file() and not set(p.relative_to(folder).parts) & set(SKIP)
                   and p.suffix not in (".pyc", ".fmu"))
    return folder, files


def copy_example(name: str, dest: Path) -> list[Path]:
    """Copy example ``name`` into ``dest`` (created); a file already there is never overwritten."""
    folder, files = example_files(name)
    there = [f for f in files if (dest / f).exists()]
    if there:
        raise InputError(f"{dest}: already holds {', '.join(str(f) for f in there[:4])}"
                         f"{' ...' if len(there) > 4 else ''}; choose an empty folder")
    out = []
    for f in files:
        (dest / f).parent.mkdir(parents=True, exist_ok=True)
        out.append(Path(shutil.copy2(folder / f, dest / f)))
    return out


def cmd_example(args: argparse.Namespace) -> int:
    if args.name is None:
        for name, what in EXAMPLES.items():
            print(f"{name:<16} {what}")
        return 0
    if args.dest is None:
        raise InputError(f"example {args.name}: give the folder to copy it into, e.g. "
                         f"suspension example {args.name} my-{args.name}")
    dest = Path(args.dest)
    if dest.exists() and not dest.is_dir():
        raise InputError(f"{dest}: is a file; give a folder")
    files = copy_example(args.name, dest)
    print(f"copied {len(files)} files of the example {args.name} into {dest}: {', '.join(f.name for f in files)}")
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("example", help="list the worked examples, or copy one into a folder of yours")
    p.add_argument("name", nargs="?", choices=sorted(EXAMPLES), help="the example (without it: the list)")
    p.add_argument("dest", nargs="?", help="the folder to copy it into (created; nothing there is overwritten)")
    p.set_defaults(func=cmd_example)
