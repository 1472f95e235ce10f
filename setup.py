"""The build's hooks: the committed FMUs of ``fmus/`` and the worked examples of ``examples/``
become package data of ``orchestrator``, and the compiled extension names no folder of the build machine.

Everything else about the build is in ``pyproject.toml``. ``fmus/`` stays at the top of the
repository (hosts and users take the FMUs from there); in a wheel (``pip install .``,
``python -m build``) they are installed as ``orchestrator/fmus/*.fmu``, where
:func:`orchestrator.cosim.fmu_lookup.fmu_dirs` finds them. An editable install copies nothing:
it runs from the checkout and finds the checkout's ``fmus/``. ``MANIFEST.in`` puts them into
the sdist, so that a wheel built from the sdist carries them too. The FMI 3 FMUs of ``fmus/fmi3/``
go the same way, to ``orchestrator/fmus/fmi3/``. The examples (``examples/<name>/``,
without what a build left in them) are installed as ``orchestrator/examples/<name>/``, where
``suspension example NAME DIR`` copies one out (:mod:`orchestrator.cli.example`).
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

FMU_SOURCE = "fmus"  # folder of the repository, relative to this file
FMU_PACKAGE = "orchestrator"  # installed as orchestrator/fmus/
FMU_SUBDIRS = ("", "fmi3")  # the FMI 2 FMUs, and the FMI 3 ones in fmus/fmi3/
EXAMPLE_SOURCE = "examples"  # installed as orchestrator/examples/
#: What a build or a run leaves in an example folder: not shipped.
EXAMPLE_SKIP = ("build", "__pycache__", "results", ".pytest_cache", ".ipynb_checkpoints")


class build_py_with_fmus(build_py):
    """``build_py`` whose data files include ``fmus/*.fmu`` under ``orchestrator/fmus/`` and the examples
    under ``orchestrator/examples/``."""

    def _get_data_files(self):
        files = super()._get_data_files()
        return [*files, *self._fmu_data_files(), *self._example_data_files()]

    def get_data_files_without_manifest(self):
        return [*super().get_data_files_without_manifest(), *self._fmu_data_files(), *self._example_data_files()]

    def _example_data_files(self):
        out = []
        for folder in sorted(Path(EXAMPLE_SOURCE).glob("*/")):
            files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                           if p.is_file() and not set(p.relative_to(folder).parts) & set(EXAMPLE_SKIP)
                           and p.suffix not in (".pyc", ".fmu"))
            if files:
                out.append((FMU_PACKAGE, str(folder),
                            str(Path(self.build_lib, FMU_PACKAGE, EXAMPLE_SOURCE, folder.name)), files))
        return out

    def _fmu_data_files(self):
        out = []
        for sub in FMU_SUBDIRS:
            source = Path(FMU_SOURCE, sub)
            fmus = sorted(p.name for p in source.glob("*.fmu"))
            if fmus:
                out.append((FMU_PACKAGE, str(source), str(Path(self.build_lib, FMU_PACKAGE, "fmus", sub)), fmus))
        return out


class build_ext_relocatable(build_ext):
    """``build_ext`` whose binaries hold no path of the build machine: no run path (a pyenv or conda
    interpreter links its extensions with ``-Wl,-rpath,<its lib>``), no debug information (its
    compiler flags may say ``-g``: the source and include folders), the checkout mapped to ``.``."""

    def build_extensions(self):
        link = getattr(self.compiler, "linker_so", None)
        if link:
            self.compiler.linker_so = [a for a in link if not a.startswith(("-Wl,-rpath", "-Wl,-R"))]
        if self.compiler.compiler_type == "unix":
            for ext in self.extensions:
                ext.extra_compile_args = [*ext.extra_compile_args, "-g0",
                                          f"-ffile-prefix-map={Path(__file__).resolve().parent}=."]
        super().build_extensions()


setup(cmdclass={"build_py": build_py_with_fmus, "build_ext": build_ext_relocatable})
