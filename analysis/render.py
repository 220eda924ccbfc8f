"""A picture of the grains from a run's dump series, rendered with OVITO.

`chute render RUN_DIR [--frame N] [--out PNG]` calls `render`. The dump series is what
`--set output.dump_every=N` writes: `RUN_DIR/dump/grains.<step>.lammpstrj` (LAMMPS text
dumps with id, type, radius, x, y, z, v, omega), which OVITO reads directly.

The camera looks down the x axis (along the flow, orthographic), so the picture is the
y-z section of the channel: z up, y across (y = 0 on the right, since x points into the
picture). Grains are coloured by a velocity component, by default v_x [sqrt(g D)], which
shows the layering of the downslope velocity; `color="vy"` or `"vz"` shows the rolls.
Only the grains nearest the camera are visible: this is a view of the whole depth
L of the periodic channel, not a cut.

OVITO is optional (`pip install -e '.[viz]'`). Its renderers need a Vulkan loader and a
driver even for the CPU ray tracer used here (Tachyon); on a machine without a GPU,
Debian's `libvulkan1` and `mesa-vulkan-drivers` (a software driver) do. When either
is missing, `render` raises `ViewerMissing` with what to install.
"""

from __future__ import annotations

import re
from pathlib import Path

DUMP_GLOB = "grains.*.lammpstrj"

# color choice -> (OVITO property, legend title)
COLORS: dict[str, tuple[str, str]] = {
    "vx": ("Velocity.X", "v_x [sqrt(g D)]"),
    "vy": ("Velocity.Y", "v_y [sqrt(g D)]"),
    "vz": ("Velocity.Z", "v_z [sqrt(g D)]"),
    "speed": ("Velocity Magnitude", "|v| [sqrt(g D)]"),
}

INSTALL_OVITO = ("OVITO's Python module is not installed: pip install -e '.[viz]' "
                 "(or pip install ovito) in this environment")
INSTALL_VULKAN = ("OVITO's renderer could not start its Vulkan graphics backend: it needs "
                  "a Vulkan loader and a driver, even without a GPU. On Debian/Ubuntu: "
                  "apt-get install libvulkan1 mesa-vulkan-drivers (a software driver)")


class ViewerMissing(RuntimeError):
    """A viewer package or the graphics driver it needs is missing; says what to install."""


def dump_frames(run_dir: str | Path) -> list[Path]:
    """The dump files of a run, in step order.

    Raises:
        FileNotFoundError: the run wrote no dump (it ran without output.dump_every).
    """
    run_dir = Path(run_dir)
    frames = sorted((run_dir / "dump").glob(DUMP_GLOB), key=_step)
    if not frames:
        raise FileNotFoundError(
            f"no dump files {run_dir / 'dump' / DUMP_GLOB}: run with "
            "--set output.dump_every=N (steps) to write them")
    return frames


def _step(path: Path) -> int:
    m = re.search(r"\.(\d+)\.lammpstrj$", path.name)
    return int(m.group(1)) if m else -1


def load_dump(run_dir: str | Path):
    """The run's dump series as an OVITO pipeline (one animation frame per dump file).

    Its particles carry Position, Radius, Velocity, Angular Velocity, Particle Identifier
    and Particle Type, in reduced units (D, sqrt(g D), sqrt(g/D)).

    Raises:
        ViewerMissing: OVITO is not installed.
        FileNotFoundError: the run has no dump.
    """
    frames = dump_frames(run_dir)
    try:
        from ovito.io import import_file
    except ImportError as exc:
        raise ViewerMissing(f"{INSTALL_OVITO} ({exc})") from exc
    # A wildcard pattern makes OVITO load the whole series, in numeric step order.
    return import_file(str(frames[0].parent / DUMP_GLOB))


def render(run_dir: str | Path, out: str | Path | None = None, frame: int = -1,
           size: tuple[int, int] = (800, 600), color: str = "vx") -> Path:
    """Render one frame of the dump series, seen along the flow, to a PNG.

    Args:
        run_dir (path-like): a run directory with a `dump/` series.
        out (path-like or None): the PNG; default `RUN_DIR/figures/grains.<step>.png`.
        frame (int): index into the series (0 = first dump; negative counts from the
            end; default the last).
        size (tuple): image width and height [pixels].
        color (str): one of COLORS: "vx" (default), "vy", "vz", "speed".

    Returns:
        Path: the PNG written.

    Raises:
        ViewerMissing: OVITO, or the Vulkan loader/driver its renderer needs, is missing.
        FileNotFoundError: the run has no dump.
        IndexError: no such frame.
        ValueError: unknown color.
    """
    if color not in COLORS:
        raise ValueError(f"unknown color {color!r}; choose one of {sorted(COLORS)}")
    frames = dump_frames(run_dir)
    if not -len(frames) <= frame < len(frames):
        raise IndexError(f"frame {frame} out of range: the run has {len(frames)} dump "
                         f"frames (0..{len(frames) - 1}, or negative from the end)")
    index = frame % len(frames)
    out = (Path(run_dir) / "figures" / f"grains.{_step(frames[index])}.png" if out is None
           else Path(out))
    pipeline = load_dump(run_dir)
    from ovito.modifiers import ColorCodingModifier
    from ovito.qt_compat import QtCore
    from ovito.vis import ColorLegendOverlay, TachyonRenderer, TextLabelOverlay, Viewport

    prop, title = COLORS[color]
    coding = ColorCodingModifier(property=prop, gradient=ColorCodingModifier.Viridis())
    pipeline.modifiers.append(coding)
    # The cell's top is the drop height, far above the flow: frame the grains, not it.
    pipeline.source.data.cell.vis.enabled = False
    pipeline.add_to_scene()
    align = QtCore.Qt.AlignmentFlag
    vp = Viewport(type=Viewport.Type.Ortho, camera_dir=(1, 0, 0), camera_up=(0, 0, 1))
    vp.overlays.append(ColorLegendOverlay(
        modifier=coding, title=title, orientation=QtCore.Qt.Orientation.Vertical,
        alignment=align.AlignRight | align.AlignVCenter, font_size=0.05))
    vp.overlays.append(TextLabelOverlay(
        text="step [Timestep], looking downslope (x into the picture)",
        alignment=align.AlignLeft | align.AlignTop, font_size=0.035))
    vp.zoom_all(size)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        vp.render_image(filename=str(out), size=size, frame=index,
                        renderer=TachyonRenderer())
    except RuntimeError as exc:
        if "vulkan" in str(exc).lower():
            raise ViewerMissing(f"{INSTALL_VULKAN}. OVITO said: {str(exc).splitlines()[0]}"
                                ) from exc
        raise
    finally:
        pipeline.remove_from_scene()
    return out
