"""The (theta, holdup) phase diagram (issue 41): `chute phase-map`.

    chute phase-map RUN_DIRS... --out DIR [--open]

Writes into DIR, from the runs of the 2013 paper's channel among RUN_DIRS
(`analysis.phase_map`: complete runs, any level and start):

- `phase_map.md`: one row per point (theta, holdup, measured holdup, regime and why,
  flow rate, level, start), the flow-rate law per angle (Q = a H^b with errors, where an
  angle has FIT_MIN_HOLDUPS holdups), and one state per regime (the path to open);
- `phase_map.png`: the points in the (theta, H) plane, a marker and colour per regime (the
  paper's style: regions of points, labelled); `flow_rate.png`: Q against H, log-log,
  per angle, with the fitted laws;
- `phase_map.nc`: the same (`phase_map.map_dataset`).

`--open` draws, for one point of each regime (the first in the table), the transverse
map of its steady mean (`figures_maps.draw_overview`: KE history and the (y, z) velocity
map) into DIR/regimes/REGIME/, and prints which state it is.

Reporting (analysis.reporting): imports the pure analysis and figures_style; nothing of
study but its base layer.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from study.rundir import RunDir

from ..patterns import REGIMES_2015
from ..phase_map import FIT_MIN_HOLDUPS, FlowRateLaw, MapPoint, flow_rate_law, map_dataset, map_points

#: a colour and a marker per 2015 regime (the figure's legend order: REGIMES_2015)
STYLE = {
    "arrested": ("0.45", "x"), "accelerating": ("0.2", "^"),
    "supported_oscillating": ("tab:purple", "P"), "supported_asymmetric": ("tab:pink", "X"),
    "supported": ("tab:red", "D"), "superposed_rolls": ("tab:orange", "s"),
    "basal_ordered_layer": ("tab:olive", "h"), "rolls": ("tab:green", "o"),
    "unidirectional": ("tab:blue", "v"), "unclassified": ("0.6", "."),
}
#: offsets in theta [deg] of the points that share a (theta, H): side by side, not hidden
SPREAD = 0.18


def _rel(path: str) -> str:
    p = Path(path)
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.as_posix()


def figure(points: Sequence[MapPoint], path: Path) -> Path:
    """phase_map.png: the points in the (theta, H) plane, one marker per run."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from .figures_style import THETA_LABEL, _new_fig, save_png

    fig, ax = _new_fig(figsize=(6.4, 4.6))
    groups: dict[tuple[float, float], list[MapPoint]] = {}
    for p in points:
        groups.setdefault((p.theta_deg, p.holdup), []).append(p)
    for (th, h), ps in sorted(groups.items()):
        for k, p in enumerate(ps):
            c, m = STYLE.get(p.regime, STYLE["unclassified"])
            dx = (k - (len(ps) - 1) / 2.0) * SPREAD
            ax.plot([th + dx], [h], ls="", marker=m, color=c, ms=8, mfc=c if p.core_measured else "white",
                    mec=c, mew=1.4)
    seen = [r for r in REGIMES_2015 if any(p.regime == r for p in points)]
    handles = [Line2D([], [], ls="", marker=STYLE[r][1], color=STYLE[r][0], ms=7, label=r.replace("_", " "))
               for r in seen]
    if any(not p.core_measured for p in points):
        handles.append(Line2D([], [], ls="", marker="o", color="0.3", mfc="white",
                              label="open: core motion not measured"))
    ax.legend(handles=handles, fontsize=7, frameon=False, loc="upper left")
    ax.set_xlabel(THETA_LABEL)
    ax.set_ylabel(r"mass holdup $\tilde H$ [$D$]")
    ax.set_title(f"2015 regimes of {len(points)} runs of the 2013 channel (flat base, W = 68 D)", fontsize=9)
    if points:
        hs = [p.holdup for p in points]
        ax.set_ylim(0, max(hs) * 1.25 + 0.5)
    out = save_png(fig, path)
    plt.close(fig)
    return out


def flow_rate_figure(points: Sequence[MapPoint], laws: Sequence[FlowRateLaw], path: Path) -> Path:
    """flow_rate.png: Q against the measured holdup, log-log, per angle, with the laws."""
    import matplotlib.pyplot as plt

    from .figures_style import _colors, _new_fig, save_png

    fig, ax = _new_fig(figsize=(5.6, 4.2))
    flowing = [p for p in points if np.isfinite(p.flow_rate) and p.flow_rate > 0]
    thetas = sorted({p.theta_deg for p in flowing})
    reps = [next(p for p in flowing if p.theta_deg == th) for th in thetas]  # one per angle
    colours = dict(zip(thetas, _colors(reps))) if thetas else {}
    for th in thetas:
        ps = [p for p in flowing if p.theta_deg == th]
        ax.plot([p.holdup_measured for p in ps], [p.flow_rate for p in ps], "o", color=colours[th], ms=5,
                label=f"{th:g}°")
    for law in laws:
        h = np.geomspace(min(law.holdups) * 0.9, max(law.holdups) * 1.1, 20)
        ax.plot(h, law.prefactor * h ** law.exponent, "-", lw=0.9, color=colours.get(law.theta_deg, "0.3"),
                label=f"{law.theta_deg:g}°: b = {law.exponent:.2f} ± {law.exponent_error:.2f}")
    if flowing:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.legend(fontsize=6, frameon=False, ncol=2)
    ax.set_xlabel(r"measured mass holdup $\tilde H$ [$D$]")
    ax.set_ylabel(r"flow rate per unit width $Q$ [$D\sqrt{gD}$]")
    ax.set_title("flow rate against holdup (the 2015 scaling law)", fontsize=9)
    out = save_png(fig, path)
    plt.close(fig)
    return out


def _num(x: float, fmt: str = ".3g") -> str:
    return "—" if x is None or not math.isfinite(x) else format(x, fmt)


def markdown(points: Sequence[MapPoint], laws: Sequence[FlowRateLaw]) -> str:
    """phase_map.md."""
    lines = ["# The (θ, holdup) phase diagram (issue 41)", "",
             "Written by `chute phase-map` (analysis/phase_map.py, analysis/reporting/phase_map.py). "
             "One row per complete run of the 2013 paper's channel (flat base, side walls, W = 68 D, "
             "L = 20 D, μ_gg 0.33; any numerics level and start): the scene's holdup H and the measured "
             "one (∫ν dz), the 2015 regime (`analysis.patterns.classify_2015`; *: the core's motion not "
             "measured, the file averaged before its per-window offsets were stored, so no symmetry "
             "breaking can show), the flow rate per unit width Q = ∫∫ ν v_x dy dz / W [D √(gD)] of the "
             "steady mean, the level and the start. Regimes: docs/phase-diagram.md.", "",
             "![the points in the (θ, H) plane](phase_map.png)", "",
             "Order parameters (docs/phase-diagram.md, thresholds in analysis/patterns.py): |ψ| the "
             "strongest streamfunction cell [D √(gD)] (rolls >= 0.02), balance the cells' vertical "
             "balance (superposed >= 0.5), contrast the support under the core (supported >= 0.5), "
             "offset and sway the dense core's mean offset and sway amplitude over W (broken >= 0.05).", "",
             "| θ | H | H measured | regime | Q | \\|ψ\\| | balance | contrast | offset | sway | level | start "
             "| run | why |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in points:
        lines.append(f"| {p.theta_deg:g} | {p.holdup:g} | {_num(p.holdup_measured)} | "
                     f"{p.regime}{'' if p.core_measured else '*'} | {_num(p.flow_rate)} | "
                     f"{_num(p.strongest_cell, '.2g')} | {_num(p.roll_vertical_balance, '.2f')} | "
                     f"{_num(p.support_contrast, '.2f')} | {_num(p.core_mean_offset, '+.3f')} | "
                     f"{_num(p.core_sway_amplitude, '.3f')} | {p.level} | "
                     f"{p.start} | `{_rel(p.path)}` | {p.reason} |")
    lines += ["", "## The flow-rate law", "",
              f"Per angle with at least {FIT_MIN_HOLDUPS} holdups among its flowing points: "
              "Q = a H^b fitted in log-log (measured H), standard errors from the fit.", "",
              "![Q against H](flow_rate.png)", ""]
    if laws:
        lines += ["| θ | points | holdups | b | a [D √(gD)] |", "|---|---|---|---|---|"]
        lines += [f"| {law.theta_deg:g} | {law.n} | {', '.join(f'{h:g}' for h in law.holdups)} | "
                  f"{law.exponent:.3f} ± {law.exponent_error:.3f} | {law.prefactor:.3g} ± "
                  f"{law.prefactor_error:.2g} |" for law in laws]
    else:
        lines.append(f"No angle has {FIT_MIN_HOLDUPS} holdups yet: no law fitted.")
    lines += ["", "## One state per regime", ""]
    for r in REGIMES_2015:
        p = next((q for q in points if q.regime == r), None)
        if p is not None:
            lines.append(f"- {r}: `{_rel(p.path)}` (θ = {p.theta_deg:g}, H = {p.holdup:g})"
                         + (f", state `{_rel(p.state)}`" if p.state else ", no compact state"))
    return "\n".join(lines) + "\n"


def write_phase_map(run_dirs: Sequence[str | Path], out: str | Path, *, open_states: bool = False,
                    points: Sequence[MapPoint] | None = None) -> list[Path]:
    """Write phase_map.md, .png, .nc and flow_rate.png of `run_dirs` (or of `points`, their
    map points if already measured) into `out`; with `open_states`, one overview per
    regime into out/regimes/REGIME/."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = map_points(run_dirs) if points is None else list(points)
    laws = flow_rate_law(points)
    written = [out / "phase_map.md"]
    written[0].write_text(markdown(points, laws))
    written.append(figure(points, out / "phase_map.png"))
    written.append(flow_rate_figure(points, laws, out / "flow_rate.png"))
    nc = out / "phase_map.nc"
    map_dataset(points, laws).to_netcdf(nc)
    written.append(nc)
    if open_states:
        from .figures_maps import draw_overview

        for r in REGIMES_2015:
            p = next((q for q in points if q.regime == r), None)
            if p is not None:
                written.append(draw_overview(p.path, out / "regimes" / r))
    return written


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="chute phase-map", description=(
        "The (theta, holdup) phase diagram of the 2015 follow-up (issue 41) from run directories: "
        "each complete run of the 2013 channel with its 2015 regime and flow rate, the flow-rate "
        "law per angle; writes phase_map.md, phase_map.png, flow_rate.png, phase_map.nc."))
    ap.add_argument("runs", nargs="+", type=Path, help="run directories, or directories of them (any depth)")
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument("--open", action="store_true", help="draw one state of each regime (DIR/regimes/REGIME/)")
    args = ap.parse_args(argv)
    missing = [str(p) for p in args.runs if not p.exists()]
    if missing:
        print(f"chute phase-map: no such directory: {', '.join(missing)}", file=sys.stderr)
        return 2
    points = map_points(args.runs)
    if not points:
        print(f"chute phase-map: no complete run of the 2013 channel (flat base, side walls, W = 68, L = 20, "
              f"mu_gg 0.33) with {RunDir.FIELDS} under {', '.join(map(str, args.runs))}: nothing to map",
              file=sys.stderr)
        return 2
    written = write_phase_map(args.runs, args.out, open_states=args.open, points=points)
    for p in written:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
