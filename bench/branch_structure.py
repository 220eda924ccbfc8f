"""What differs between the two branches of the unidirectional range (issue: the start
selects the branch): structure of the committed steady states at 16 and 18 deg, slow
(reached from the drop or from below) against fast (reached from above), from one
compact state each (`analysis.structure.describe`), with the convective 21 deg state as
a control. Writes results/branches/structure.md.

    .venv/bin/python bench/branch_structure.py     # ~10 s, no simulation
"""

from __future__ import annotations

from pathlib import Path

from analysis.structure import BASAL_GAP, ROLLING_SLIP, Grains, describe
from study.engine.state import load_state

ROOT = Path(__file__).resolve().parents[1]
STATES = [  # (angle, branch, numerics, how reached, run directory)
    (16, "slow", "paper", "from the drop", "results/brodu2013/theta_deg=16"),
    (16, "slow", "spc10-cal", "from the drop", "results/brodu2013-spc10cal/theta_deg=16"),
    (16, "fast", "spc10-cal", "from above (continued down from the convective branch)",
     "results/brodu2013-spc10cal-down/theta_deg=16"),
    (18, "slow", "paper", "from below (spc10-cal 18 from 17)", "results/brodu2013-ff/theta_deg=18"),
    (18, "fast", "paper", "from above", "results/brodu2013-ff-down/theta_deg=18"),
    (21, "convective", "paper", "from the drop", "results/brodu2013/theta_deg=21"),
    # 17 deg, and the flat levels between the branches that the launch map and the long
    # runs found (results/launch: launch_map.md's verdict "between", README.md)
    (17, "slow", "spc10-cal", "from the drop (lattice, seed 2013)", "results/brodu2013-spc10cal/theta_deg=17"),
    (17, "slow", "spc10-cal", "from the drop (random, seed 2, U0 = 0)",
     "results/launch/map/theta=17_U0=0_random_seed=2"),
    (17, "slow", "spc10-cal", "from the drop (lattice, seed 1, U0 = 0)",
     "results/launch/map/theta=17_U0=0_lattice_seed=1"),
    (17, "between", "spc10-cal", "from the drop (random, seed 1, U0 = 0)",
     "results/launch/map/theta=17_U0=0_random_seed=1"),
    (17, "between", "spc10-cal", "launched (random, seed 1, U0 = 4)", "results/launch/map/theta=17_U0=4_random_seed=1"),
    (17, "fast", "spc10-cal", "from above", "results/brodu2013-spc10cal-down/theta_deg=17"),
    (15, "level between", "spc10-cal", "from above, after 3,600 (fell from KE 19 to 13)",
     "results/launch/fast15-long"),
    (16, "level between", "spc10-cal", "launched (U0 = 6), after 5,000 (fell from KE 14 to 8)",
     "results/launch/map-long/theta=16_U0=6_random_seed=1"),
]
COLUMNS = [("kinetic_energy", "KE [m g D]", "{:.2f}"), ("bulk_packing_fraction", "bulk ν", "{:.3f}"),
           ("layer_spacing", "layer spacing [D]", "{:.2f}"), ("psi6_basal", "<|ψ6|> basal", "{:.2f}"),
           ("psi6_layers", "<|ψ6|> layers 1-3", "{:.2f}"), ("n_basal", "basal grains", "{:d}"),
           ("basal_vx", "basal v_x [√(gD)]", "{:.2f}"), ("slip_ratio", "slip / v_x", "{:.2f}"),
           ("rolling_fraction", "rolling", "{:.2f}")]


def main() -> str:
    lines = ["# The two branches at 16-18 deg, and the levels between them: structure of the committed "
             "steady states", "",
             "Written by `bench/branch_structure.py` from one compact state (`state.npz`, the run's "
             "last checkpoint) per run: instantaneous values, not time averages. ν: packing fraction "
             "(exact sphere-slab volumes, 0.05 D slabs, mean over the middle half of the dense "
             "layer); layers: peaks of ν(z); <|ψ6|>: in-plane hexatic order (`freud.order.Hexatic`, "
             f"six nearest neighbours) of the basal grains (centre within {BASAL_GAP:g} D of "
             "touching the base) and of the first three layers; slip: the basal grains' contact-point "
             f"velocity v_x - ω_y r over their mean v_x; rolling: the share with |slip| < "
             f"{ROLLING_SLIP:g} |v_x|.", "",
             "| θ | branch | numerics | reached | " + " | ".join(c[1] for c in COLUMNS) + " |",
             "|---" * (4 + len(COLUMNS)) + "|"]
    rows = []
    for theta, branch, level, how, run in STATES:
        d = describe(Grains.from_state(load_state(ROOT / run / "state.npz")))
        cells = [fmt.format(d[k]) for k, _, fmt in COLUMNS]
        rows.append(((theta, d["kinetic_energy"]),
                     f"| {theta} | {branch} | {level} | {how} ([state]({Path('..') / '..' / run}/)) | "
                     + " | ".join(cells) + " |"))
    lines += [line for _, line in sorted(rows, key=lambda r: r[0])]  # by angle, then by KE
    lines += ["", "## Reading", "",
              "Measured: on the slow branch the basal layer is a nearly full, ordered monolayer "
              "(<|ψ6|> 0.8; ~1,450 basal grains on 20 x 68 D, about 92 % of a close-packed "
              "monolayer's ~1,570), the layers above it are as ordered, and the basal grains slide "
              "(their contact point moves at about half their v_x). On the fast branch at the same "
              "angle the basal layer is sparse and disordered (<|ψ6|> 0.36-0.47, ~70 % of the "
              "slow branch's grains) and the basal grains come closer to rolling (slip 0.27-0.29 of "
              "v_x), as in the paper's description of long rolling contacts with the base "
              "interrupted by rebounds; the bulk is 0.03-0.04 looser.",
              "",
              "Between the branches (the launch map's flat 17 deg states at KE ~13, and the long "
              "runs' late levels, 15 deg at KE 13 and 16 deg at KE 8): the basal layer's grain count, "
              "order and slip lie between the two branches' at the same angle, in the order of the "
              "KE (its rolling share is about the same on all, 0.33-0.39 at 16-17 deg). At "
              "17 deg, slow / between / fast: basal grains 1,396 / 1,255-1,274 / 853, basal "
              "<|ψ6|> 0.76 / 0.62-0.68 / 0.41, slip / v_x 0.42 / 0.32-0.33 / 0.23, bulk ν 0.587 / "
              "0.583-0.585 / 0.545; the layers 1-3 stay as ordered as the slow branch's (0.77-0.79 "
              "against 0.77 and 0.55). The two slower 17 deg drops of session 37 (random seed 2 at "
              "KE 2.1, lattice seed 1 at 3.6) extend the same order below the committed slow state: "
              "1,462 and 1,430 basal grains, basal <|ψ6|> 0.84 and 0.80, bulk ν 0.600 and 0.592; over "
              "the six 17 deg states, from KE 2.1 to 32, the basal grain count, its order and the "
              "bulk packing fraction fall in the order of the KE without exception. So the basal "
              "layer does not come in two states but in a range, and the steady KE follows how full "
              "and ordered it is: one instant per run, a correlation over nine states, not a "
              "mechanism.",
              "",
              "A hypothesis it suggested: a pile dropped at rest settles into the ordered "
              "basal monolayer before it accelerates, and sliding ordered layers on the frictional "
              "base (μ_w = 0.596) hold the flow slow. The base's share of the dissipation "
              "([dissipation.md](dissipation.md), `bench/dissipation.py`: the power budget of these "
              "states, each run on 10 √(D/g), the base's, side walls' and grain/grain contact powers "
              "measured apart and balancing gravity's input within 2 %; 4.6 % at 21 deg over 10 √(D/g), "
              "0.4 % over 30, `--only 21 --time 30`, base 0.24, grain/grain 0.74) does not "
              "bear out its energy side: the base takes 16-23 % of the dissipation on every state, "
              "less on the slow branch at 16 deg (0.16 against the fast 0.21) and the same on both at "
              "17-18 deg (0.20-0.22); the grain/grain contacts take 70-83 %, the side walls 1-2 %. "
              "What differs is the contact network: at an instant the slow 16 deg state has 0.56 "
              "contacts per grain and 640 grains touching the base, the fast one 0.07 and 66 (17 deg "
              "slow / between / fast: 0.17 / 0.09 / 0.07 and 210 / 97 / 50): enduring contacts on the "
              "slow branch, collisions on the fast one."]
    text = "\n".join(lines) + "\n"
    out = ROOT / "results" / "branches" / "structure.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return text


if __name__ == "__main__":
    main()
