"""`python -m study.plugin [--force]`: compile the LAMMPS plugin and print its path."""

import sys

from .build import PluginBuildError, build_plugin


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        path = build_plugin(force="--force" in argv)
    except PluginBuildError as err:
        print(f"chute: {err}", file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
