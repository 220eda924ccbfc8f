"""Scenes: TOML loading, overrides, resolved output, and refusal of bad input."""

from __future__ import annotations

import math

import pytest

from study import SceneError, load_scene
from study.scene import Scene, tomllib

from conftest import ROOT

ROOT_INPUTS = ROOT / "inputs"


def test_reference_scene_is_table_I(reference_path):
    s = load_scene(reference_path)
    gg, gw = s.material.grain_grain, s.material.grain_wall
    assert (gg.e_n, gg.e_t, gg.mu, gg.k_n) == (0.972, 0.25, 0.33, 2.0e5)
    assert (gw.e_n, gw.e_t, gw.mu, gw.k_n) == (0.8, 0.35, 0.596, 2.0e5)
    assert s.dt == 1.0e-4
    c = s.channel
    assert (c.L, c.W, c.mass_holdup, c.base, c.side_walls) == (20.0, 68.0, 4.0, "flat", True)
    assert s.grains.polydispersity == 0.10


def test_grain_count_from_holdup(reference_path):
    s = load_scene(reference_path)
    # <D^3> of D uniform in [0.9, 1.1] is 1.01; the paper quotes 10,288 grains
    expected = 4.0 * 20.0 * 68.0 / (math.pi / 6 * 1.01)
    assert abs(s.n_grains - expected) <= 1
    assert abs(s.n_grains - 10288) / 10288 < 0.01


def test_override_sets_key(reference_path):
    s = load_scene(reference_path, ["channel.theta_deg=18", "numerics.pair_model=hooke/history"])
    assert s.channel.theta_deg == 18.0
    assert s.numerics.pair_model == "hooke/history"


def test_steps_per_contact_replaces_dt(reference_path):
    s = load_scene(reference_path, ["numerics.dt=none", "numerics.steps_per_contact=25"])
    assert s.dt == pytest.approx(s.mean_contact_time / 25, rel=1e-12)


def test_resolved_scene_round_trips(reference_path):
    s = load_scene(reference_path, ["channel.theta_deg=21"])
    again = Scene.from_dict(tomllib.loads(s.to_toml()))
    assert again == s


@pytest.mark.parametrize("override, key", [
    ("channel.thta_deg=18", "channel.thta_deg"),                  # unknown key
    ("bogus.x=1", "bogus"),                                        # unknown section
    ("channel.theta_deg=\"steep\"", "channel.theta_deg"),          # wrong type
    ("channel.side_walls=1", "channel.side_walls"),                # wrong type (int for bool)
    ("material.grain_grain.e_n=1.2", "material.grain_grain.e_n"),  # e outside (0, 1]
    ("material.grain_wall.e_n=0", "material.grain_wall.e_n"),
    ("material.grain_grain.e_t=-0.1", "material.grain_grain.e_t"),
    ("material.grain_wall.mu=-0.2", "material.grain_wall.mu"),     # mu < 0
    ("channel.theta_deg=0", "channel.theta_deg"),                  # theta outside (0, 90)
    ("channel.theta_deg=90", "channel.theta_deg"),
    ("channel.W=1.5", "channel.W"),                                # W < 2 D
    ("numerics.dt=2e-3", "numerics.dt"),                           # past the stability bound
    ("channel.mass_holdup=0", "channel.mass_holdup"),              # holdup <= 0
    ("channel.mass_holdup=-1", "channel.mass_holdup"),
    ("channel.base=\"wavy\"", "channel.base"),
    ("numerics.steps_per_contact=10", "numerics"),                 # both dt and steps given
])
def test_bad_input_is_refused_naming_the_key(reference_path, override, key):
    with pytest.raises(SceneError) as exc:
        load_scene(reference_path, [override])
    assert key in str(exc.value)


def test_unstable_dt_message_gives_the_bound(reference_path):
    import re

    with pytest.raises(SceneError) as exc:
        load_scene(reference_path, ["numerics.dt=2e-3"])
    bound = float(re.search(r"stability bound ([0-9.e+-]+)", str(exc.value)).group(1))
    # Independent: the shortest contact is grain/grain between two 0.9 D grains,
    # m_eff = 0.9^3 / 2, tau = pi / sqrt(k_n / m_eff * (1 - zeta^2)); bound = tau / 8
    # (measured: e_n > 1 from tau / 6, bench/stability_dt.py).
    le = math.log(0.972)
    zeta2 = le**2 / (math.pi**2 + le**2)
    tau = math.pi / math.sqrt(2.0e5 / (0.9**3 / 2) * (1 - zeta2))
    assert bound == pytest.approx(tau / 8, rel=1e-3)  # message prints 4 significant digits


def test_unsafe_dt_allowed_when_asked(reference_path):
    s = load_scene(reference_path, ["numerics.dt=2e-3", "numerics.allow_unsafe_dt=true"])
    assert s.dt == 2e-3


def test_missing_file_is_a_scene_error(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        load_scene(tmp_path / "nope.toml")


def test_demo_scene_loads():
    s = load_scene(None)
    assert s.name == "demo" and s.n_grains > 100


def test_a_partial_material_table_keeps_the_other_defaults(tmp_path):
    """Overriding one key of a table the file leaves out keeps that table's defaults."""
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n[channel]\nW = 16.0\n')
    s = load_scene(p, ["material.grain_grain.k_n=2e4"])
    assert s.material.grain_grain.k_n == 2e4
    assert (s.material.grain_grain.e_n, s.material.grain_grain.mu) == (0.972, 0.33)
    assert s.material.grain_wall.k_n == 2e5


def test_a_material_missing_keys_is_named(tmp_path):
    from study.scene import Material, _build

    with pytest.raises(SceneError, match=r"missing key\(s\) e_t, mu in \[material.grain_grain\]"):
        _build(Material, {"e_n": 0.9, "k_n": 1e5}, "material.grain_grain.")


def test_automatic_skin_grows_as_sqrt_dt_within_bounds():
    """0.1 D at the paper's dt (measured best there), sqrt(dt) growth (0.35 at the
    12.6x larger dt where 0.3 measured best), capped at 0.5; an explicit skin wins."""
    ref = ROOT_INPUTS / "brodu2013" / "reference.toml"
    assert load_scene(ref).skin == pytest.approx(0.1)
    cheap = load_scene(ref, ["numerics.dt=none", "numerics.steps_per_contact=25",
                             "material.grain_grain.k_n=5e3", "material.grain_wall.k_n=5e3"])
    assert cheap.skin == pytest.approx(0.1 * math.sqrt(cheap.dt / 1e-4)) and 0.3 < cheap.skin < 0.4
    assert load_scene(ref, ["numerics.dt=1e-2", "numerics.allow_unsafe_dt=true"]).skin == 0.5
    assert load_scene(ref, ["numerics.dt=1e-5"]).skin == 0.1
    assert load_scene(ref, ["numerics.skin=0.2"]).skin == 0.2
