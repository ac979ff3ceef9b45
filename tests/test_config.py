"""The typed config: defaults, TOML, --set, and clear errors naming the key."""

import pytest

from fw_offboard.config import ConfigError, load_config


def test_defaults_are_the_papers_tables():
    cfg = load_config()
    af, env, law = cfg.airframe, cfg.environment, cfg.law
    assert (af.mass_kg, af.wing_area_m2, af.cl_max, af.mu_roll) == (3.0, 2.0, 1.25, 0.02)
    assert (env.rho_kgpm3, env.g_mps2) == (1.22, 9.81)
    assert (law.sat_L, law.sat_M, law.k_T, law.k_theta, law.k_q) == (0.9, 1.0, 10.0, 3.3, 2.0)
    ref = cfg.reference
    assert (ref.takeoff_theta_lim_rad, ref.takeoff_c, ref.takeoff_d) == (0.22, 2.0, 15.0)
    assert (ref.landing_theta_lim_rad, ref.landing_c, ref.landing_d) == (-0.15, 1.5, 11.0)
    assert (cfg.scenario.landing_alt_m, cfg.scenario.landing_u_mps) == (50.0, 5.16)


def test_toml_file_and_set_override(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[law]\nk_T = 7\n[scenario]\nname = "landing"\n')
    cfg = load_config(f, ["law.k_q=3.5"])
    assert cfg.law.k_T == 7.0 and cfg.law.k_q == 3.5 and cfg.scenario.name == "landing"


@pytest.mark.parametrize(
    ("item", "names"),
    [
        ("law.k_X=1", "law.k_X: unknown key"),
        ("nosuch.k=1", "nosuch: unknown key"),
        ("airframe.mass_kg=-3", "airframe.mass_kg: must be > 0"),
        ("airframe.cl_max=0", "airframe.cl_max: must be > 0"),
        ("law.sat_M=0.9", "law.sat_M: must be > law.sat_L"),
        ("law.k_T=inf", "law.k_T: must be finite"),
        ("law.k_T=nan", "law.k_T: must be finite"),
        ('law.k_T="high"', "law.k_T: must be a number"),
        ("scenario.name=cruise", "scenario.name: must be one of"),
        ("sim.physics_dt_s=0.1", "sim.physics_dt_s: must be <="),
        ("law=3", "law: must be a table"),
        ("law.k_T", "expected KEY=VALUE"),
    ],
)
def test_bad_values_name_the_key(item, names):
    with pytest.raises(ConfigError) as exc:
        load_config(sets=[item])
    msg = str(exc.value)
    assert names in msg and "\n" not in msg


def test_bad_toml_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[law\nk_T = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(f)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")


def test_validate_checks_only_the_sections_asked_and_always_across_them():
    from dataclasses import replace

    from fw_offboard.config import Config, validate

    bad_mass = replace(Config(), truth=replace(Config().truth, mass_kg=float("nan")))
    with pytest.raises(ConfigError, match="truth.mass_kg: must be finite"):
        validate(bad_mass, sections={"truth"})
    assert validate(bad_mass, sections={"law"}) is bad_mass  # a campaign's base is checked
    with pytest.raises(ConfigError, match="truth.mass_kg"):
        validate(bad_mass)
    negative = replace(Config(), truth=replace(Config().truth, mass_kg=-1.0))
    with pytest.raises(ConfigError, match="truth.mass_kg: must be > 0"):
        validate(negative, sections={"truth"})
    law = Config().law
    crossed = replace(Config(), law=replace(law, sat_M=law.sat_L))  # across: M > L
    with pytest.raises(ConfigError, match="law.sat_M: must be > law.sat_L"):
        validate(crossed, sections={"truth"})
