"""bench/library_start.py calls a library start's saving a saving only when both runs
reach the same steady state: a committed run against itself agrees (0 sigma on every
observable), and two committed runs in different states at one angle do not (the paper's
settings and spc10-cal at 21 deg differ by 16 sigma in KE, and the spc10-cal point's one
500-long window gives mu_w no error)."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("library_start", ROOT / "bench" / "library_start.py")
ls = importlib.util.module_from_spec(_spec)
sys.modules["library_start"] = ls
_spec.loader.exec_module(ls)

PAPER_21 = ROOT / "results" / "brodu2013" / "theta_deg=21"
SPC10_21 = ROOT / "results" / "brodu2013-spc10cal" / "theta_deg=21"


def test_a_run_against_itself_is_the_same_state():
    text = ls.compare(PAPER_21, PAPER_21)
    assert "**Same state**" in text and "0 % saved" in text
    assert "(+0.0 σ)" in text and "no error" not in text


def test_two_states_of_one_angle_are_not_a_saving():
    text = ls.compare(SPC10_21, PAPER_21)
    assert "**Not shown to be the same state**" in text
    assert "μ_w -0.00625 (no error)" in text          # one window: no block error
    assert "KE [m g D] -2.44 (-16.2 σ)" in text
