"""The package's data files, found through `importlib.resources`: the same call finds
them in an editable install of the checkout and in an installed wheel.

    rules_path()          inputs/fidelity/rules.toml   (package study.inputs, see pyproject.toml)
    fidelity_dir()        inputs/fidelity/             (the level TOMLs of `chute fidelity`)
    demo_scene()          study/scenes/demo.toml
    plugin_source()       study/plugin/chute_plugin.cpp
    targets_path()        analysis/data/targets.toml

`require(path, what)` turns a missing one into `DataFileMissing`, which names the file
and the fix, instead of reading nothing.
"""

from __future__ import annotations

import atexit
import contextlib
from importlib import resources
from pathlib import Path

_extracted = contextlib.ExitStack()
atexit.register(_extracted.close)

REINSTALL = ("reinstall chute-study (pip install --force-reinstall chute-study; in a "
             "checkout: pip install -e .)")


class DataFileMissing(FileNotFoundError):
    """A data file the package ships is not there (a broken or partial install)."""


def data_path(package: str, relative: str = "") -> Path:
    """A file-system path of `relative` ("a/b.toml", "/"-separated; "" = the package's
    directory) inside `package`; not checked to exist. A resource that is not a file
    (a zipped install) is extracted for the life of the process."""
    res = resources.files(package)
    for part in filter(None, relative.split("/")):
        res = res / part
    if isinstance(res, Path):
        return res
    return _extracted.enter_context(resources.as_file(res))


def require(path: Path, what: str, fix: str = REINSTALL) -> Path:
    """`path` if it exists, else DataFileMissing naming it, what it is and the fix."""
    if not path.exists():
        raise DataFileMissing(f"{what} not found: {path} is missing from this installation "
                              f"of chute-study; {fix}")
    return path


def rules_path() -> Path:
    return data_path("study.inputs", "fidelity/rules.toml")


def fidelity_dir() -> Path:
    return data_path("study.inputs", "fidelity")


def demo_scene() -> Path:
    return data_path("study", "scenes/demo.toml")


def plugin_source() -> Path:
    return data_path("study.plugin", "chute_plugin.cpp")


def targets_path() -> Path:
    return data_path("analysis", "data/targets.toml")
