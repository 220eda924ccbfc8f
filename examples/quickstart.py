"""Quickstart: build a small chute, run it a little, look at a field with xarray, plot it.

    .venv/bin/python examples/quickstart.py [OUT_DIR]      # 1.7 CPU-s (605 grains)

Writes OUT_DIR/quickstart.png (default: the current directory): the downstream velocity
v_x(y, z), averaged over x and over the last averaging window, with the in-plane
(v_y, v_z) flow as arrows. tests/test_examples.py runs this script, so it stays working.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # draw to a file; no display needed
import matplotlib.pyplot as plt  # noqa: E402

from study import Simulation, load_scene  # noqa: E402


def main(out_dir: Path) -> Path:
    # The packaged demo scene, made smaller: 605 grains in a 10 x 8 D channel at 22 deg,
    # fields averaged over windows of 2 sqrt(D/g) on a 0.5 D grid.
    scene = load_scene(None, {"channel.W": 8.0, "channel.theta_deg": 22.0,
                              "sampling.window": 2.0, "sampling.every": 100,
                              "sampling.grid": 0.5, "sampling.z_max": 10.0})
    with Simulation(scene, out_dir=None, progress=False) as sim:  # out_dir=None: no files
        print(f"{sim.n_flowing} grains; running 8 sqrt(D/g) ({scene.steps(8.0):,} steps)")
        sim.run(8.0)
        print(f"t = {sim.time:.2f} sqrt(D/g), kinetic energy {sim.kinetic_energy():.3f} m g D per grain")
        timeseries, fields = sim.samplers
        ds = fields.to_dataset()  # the fields.nc schema: dims (window, z, y)
        ts = timeseries.to_dataset()  # the timeseries.nc schema: dim t

    # xarray: select the last window, reduce, print
    last = ds.isel(window=-1)
    print(ds.velocity_x)  # every variable carries long_name, units and reduced_units
    print(f"windows: {ds.sizes['window']}, the last from t = {float(last.window_start):g} "
          f"to {float(last.window_end):g}")
    vx_profile = last.velocity_x.where(last.packing_fraction > 0.1).mean("y")
    print("v_x(z), y-averaged, where the packing fraction exceeds 0.1:")
    print(vx_profile.dropna("z").to_series().round(3).to_string())
    print(f"mean kinetic energy over the run: {float(ts.kinetic_energy.mean()):.3f} m g D")

    # plot: the axes in the reduced units of the variables' `reduced_units` attribute
    # (their `units` is "1": every quantity is in units of D, m and g)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    dense = last.where(last.packing_fraction > 0.1)
    dense.velocity_x.plot(x="y", y="z", ax=ax, cmap="viridis",
                          cbar_kwargs={"label": r"$v_x$, mean velocity along $x$ [$\sqrt{gD}$]"})
    ax.set_xlabel("$y$, across the slope [$D$]")
    ax.set_ylabel("$z$, above the base [$D$]")
    # arrows in the dense flow only: above it, a few grains still fall from the drop
    sub = last.where(last.packing_fraction > 0.3).isel(y=slice(None, None, 2), z=slice(None, None, 2))
    ax.quiver(sub.y, sub.z, sub.velocity_y.transpose("z", "y"), sub.velocity_z.transpose("z", "y"),
              color="w", angles="xy")
    ax.set_title(r"$v_x(y, z)$ and $(v_y, v_z)$, $\theta$ = " + f"{scene.channel.theta_deg:g}°, $t$ = "
                 f"{float(last.window_start):.1f}-{float(last.window_end):.1f} " + r"$\sqrt{D/g}$", fontsize=9)
    out_dir.mkdir(parents=True, exist_ok=True)
    png = out_dir / "quickstart.png"
    # metadata: no "Software" (matplotlib's version) in the PNG, so a redraw is byte-identical
    fig.savefig(png, dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("."))
