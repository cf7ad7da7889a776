"""One default per fact: the in-process ``Config()``, the dataclass schemas and the YAML files agree.

``Config()`` is a run of the options its variant names say (``env=empty``, ``planner=straight``,
``avoider=none``, ``tracker=pd``): each of its groups equals that option composed from the YAML files, and
its top-level keys equal the command line's defaults. So a program that builds ``Config()`` in-process gets
exactly what ``python -m navexp.run env=empty planner=straight avoider=none tracker=pd`` runs.
"""
import dataclasses

import pytest

from conftest import compose_config

from navexp.config.schema import Config

GROUPS = ("env", "planner", "avoider", "tracker")


@pytest.fixture(scope="module")
def in_process_and_composed():
    c = Config()
    return c, compose_config(*(f"{g}={getattr(c, g).name}" for g in GROUPS))


@pytest.mark.parametrize("group", GROUPS)
def test_each_group_of_config_equals_its_option_composed(in_process_and_composed, group):
    c, composed = in_process_and_composed
    assert dataclasses.asdict(getattr(c, group)) == dataclasses.asdict(getattr(composed, group))


def test_top_level_keys_equal_the_command_line_defaults(in_process_and_composed):
    c, composed = in_process_and_composed
    for f in dataclasses.fields(Config):
        if f.name not in GROUPS:
            assert getattr(c, f.name) == getattr(composed, f.name), f.name


@pytest.mark.parametrize("group", GROUPS)
def test_each_schema_default_equals_the_option_it_names(group):
    schema = type(getattr(Config(), group))
    default = schema()
    composed = compose_config(f"{group}={default.name}")
    assert dataclasses.asdict(default) == dataclasses.asdict(getattr(composed, group))
