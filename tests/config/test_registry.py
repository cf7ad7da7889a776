"""Variant registries: one per family; the registry, the config group's YAML files and the config agree."""
import math
import re

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from conftest import REPO

from navexp.app import task as app  # noqa: F401  (registers the schemas)
from navexp.avoider import AvoiderParams, make_avoider
from navexp.sim.plant import MassChangeParams, Plant
from navexp.base.registry import Registry, UnknownVariant
from navexp.config.variants import REGISTRIES

SCHEMA_NODES = {"base_planner", "base_avoider", "base_tracker"}


@pytest.mark.parametrize("family", sorted(REGISTRIES))
def test_registry_names_are_the_config_group_options(family):
    stems = {f.stem for f in (REPO / "conf" / family).glob("*.yaml")}
    assert set(REGISTRIES[family].names()) == stems - SCHEMA_NODES


@pytest.mark.parametrize("family,name", [(f, n) for f, r in sorted(REGISTRIES.items()) for n in r.names()])
def test_each_option_sets_its_own_name(family, name):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=[f"{family}={name}"])
    assert OmegaConf.select(cfg, f"{family}.name") == name


@pytest.mark.parametrize("family", sorted(REGISTRIES))
def test_groups_are_named_after_a_member_and_cover_every_variant(family):
    reg = REGISTRIES[family]
    groups = reg.groups()
    assert sorted(n for members in groups.values() for n in members) == sorted(reg.names())
    for g, members in groups.items():
        assert g in members, f"{family} group {g!r} is not one of its variants {members}"
    for v in reg:
        assert v.summary and v.family == family and reg.group_of(v.name) == v.group


def test_registry_refuses_unknown_and_duplicate_names():
    reg = Registry("thing")
    reg.add("a", object, summary="x")
    with pytest.raises(UnknownVariant, match=r"name: unknown thing 'b'; choose one of a"):
        reg["b"]
    with pytest.raises(ValueError, match="registered twice"):
        reg.add("a", object, summary="y")
    with pytest.raises(ValueError, match="identifier"):
        reg.add("a b", object, summary="y")


def test_emotional_paper_is_the_emotional_vehicle_with_the_printed_gamma():
    rng = np.random.default_rng(3)
    a = make_avoider(AvoiderParams(name="emotional_paper", gamma_form="printed"))
    b = make_avoider(AvoiderParams(name="emotional", gamma_form="printed"))
    c = make_avoider(AvoiderParams(name="plain"))
    differs = False
    for _ in range(200):
        S, G = rng.uniform(0, 1, 5), rng.uniform(0, 1, 5)
        va, vb, vc = a.step(S, G, 0.005), b.step(S, G, 0.005), c.step(S, G, 0.005)
        assert va == vb
        differs |= va != vc
    assert differs  # the amygdala acts: not the plain vehicle


def test_plant_next_mass_is_the_mass_the_next_step_integrates_with():
    p = Plant(mass_change=MassChangeParams(time_s=0.02, m_new=0.75), T0=0.005)
    p.reset([0, 0, 0, 0, 0], np.random.default_rng(0))
    seen = []
    for _ in range(8):
        m, I = p.next_mass()
        assert (m, I) == (p.m, p.I)  # p.m, p.I read before a step are that step's (what the episode logs)
        p.step(0.01, 0.01)
        seen.append(m)
    assert seen[:4] == [0.5] * 4 and seen[4:] == [0.75] * 4  # the change at the start of the period at t = 0.02
    assert math.isclose(p.I, 0.0006 * 0.75 / 0.5)


@pytest.mark.parametrize("family", sorted(REGISTRIES))
def test_readme_option_table_lists_every_variant(family):
    rows = [ln for ln in (REPO / "README.md").read_text().splitlines() if ln.startswith(f"| `{family}` |")]
    assert len(rows) == 1, f"README: no single option-table row for {family}"
    options = rows[0].split("|")[2]
    listed = set(re.findall(r"`([a-z0-9_]+)`", options))
    assert listed == set(REGISTRIES[family].names()), (listed, REGISTRIES[family].names())
