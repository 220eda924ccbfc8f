"""The chute-study LAMMPS plugin: `pair chute/granular` and `fix chute/walls` (C++).

`plugin_path()` returns the compiled shared object, building it first if needed
(`python -m study.plugin` builds it explicitly; the README's install step does).
"""

from .build import PluginBuildError, build_plugin, plugin_path

__all__ = ["PluginBuildError", "build_plugin", "plugin_path"]
