"""navexp.app.yamldump.to_yaml (libyaml's emitter) writes the same text as OmegaConf.to_yaml (PyYAML's), on every
config navexp ships: each experiment bundle and each option of each group, composed with the hydra node as a
sweep job sees it, dumped unresolved (Hydra's .hydra/config.yaml and hydra.yaml), resolved (the MCAP log's
config) and as the overrides list; and on hostile strings (numbers, bools, nulls, colons, quotes, unicode,
long lines, interpolation syntax) where the two emitters could choose different quoting or wrapping."""
import pytest
from omegaconf import OmegaConf, open_dict

from conftest import REPO, compose_dictconfig

from navexp.app.yamldump import C_EMITTER, _unresolved, to_yaml

pytestmark = pytest.mark.skipif(not C_EMITTER, reason="PyYAML built without libyaml: to_yaml is OmegaConf's")


def _options(group):
    return sorted(p.stem for p in (REPO / "conf" / group).glob("*.yaml"))


CASES = ([["experiment=" + e] for e in _options("experiment")]
         + [[f"{g}={o}"] for g in ("env", "planner", "avoider", "tracker", "tracking") for o in _options(g)]
         + [["experiment=fig14_rule1", "avoider=plain", "tracker=rbf_lms", "seed=7", "tags=[a,b]",
             "notes='x: y'", "env.layout.seed=3"]])


@pytest.fixture(scope="module")
def composed():
    out = {}
    for ovr in CASES:
        out[" ".join(ovr)] = (ovr, compose_dictconfig(*ovr, hydra_node=True))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("case", [" ".join(c) for c in CASES])
def test_same_text_as_omegaconf_on_every_shipped_config(composed, case):
    ovr, cfg = composed[case]
    from hydra.core.hydra_config import HydraConfig

    HydraConfig.instance().set_config(cfg)  # ${hydra:...} resolves as in a job
    task = cfg.copy()
    with open_dict(task):
        del task["hydra"]
    hydra_node = OmegaConf.masked_copy(cfg, "hydra")
    resolved = OmegaConf.to_container(task, resolve=True)
    for what, obj in (("task config", task), ("hydra node", hydra_node), ("resolved", resolved),
                      ("overrides", OmegaConf.create(ovr))):
        assert to_yaml(obj) == OmegaConf.to_yaml(obj), what
    assert to_yaml(task, resolve=True) == OmegaConf.to_yaml(task, resolve=True)
    # the sweep's reading of the nodes is OmegaConf's to_container, and its entry-by-entry dump (one slot for
    # every shipped config in turn: each one's entries against the previous config's) the same text
    for obj in (task, hydra_node):
        assert _unresolved(obj) == OmegaConf.to_container(obj, enum_to_str=True)
    for slot, obj in (("config.yaml", task), ("hydra.yaml", hydra_node), ("run.mcap", resolved)):
        assert to_yaml(obj, reuse=slot) == OmegaConf.to_yaml(obj), slot


HOSTILE = ["1", "1.5", "1e3", "-.inf", ".nan", "0x1F", "0o17", "1_000", "true", "False", "yes", "off", "null",
           "~", "", " ", " lead", "trail ", "a: b", "a #b", "#c", "- x", "? q", "!tag", "&anchor", "*ref",
           "%pct", "@at", "`tick", "'single'", '"double"', "multi\nline", "tab\there", "ü ñ 日本", "emoji 🙂",
           "x" * 200, " ".join(["word"] * 40), "[1, 2]", "{a: 1}", "2026-12-21", "12:30:00", "=", "a=b,c",
           "C:\\path", "/abs/path", "\\${escaped}", "<<", "|", ">", "-", "--", "---", "...", "\x7f", "é\u2028"]


@pytest.mark.parametrize("s", HOSTILE)
def test_same_text_on_hostile_strings(s):
    data = {"k": s, "list": [s, 1, 2.5, None, True], "nested": {s or "empty": s}, "num": 1e-300, "neg": -0.0}
    assert to_yaml(data) == OmegaConf.to_yaml(data)
    assert to_yaml(OmegaConf.create({"k": s.replace("$", "")})) == OmegaConf.to_yaml({"k": s.replace("$", "")})


def test_falls_back_where_omegaconf_would_parse_interpolations():
    data = {"a": 1, "b": "${a}"}
    assert to_yaml(data) == OmegaConf.to_yaml(data)
    assert to_yaml(data, resolve=True) == OmegaConf.to_yaml(data, resolve=True) == "a: 1\nb: 1\n"


def test_entries_kept_between_dumps_only_for_the_same_value():
    """``reuse``: an entry is written again whenever its value differs from the slot's last one in anything that
    changes the text (its type: 1, 1.0, True, '1'; a float's sign; the order of keys; a nested list), and the
    text is OmegaConf's for each document of the sequence."""
    docs = [{"a": 1, "b": {"x": 1, "y": [1, 2]}, "c": "s"},
            {"a": 1.0, "b": {"x": 1, "y": [1, 2]}, "c": "s"},
            {"a": True, "b": {"x": 1.0, "y": [1, 2]}, "c": "s"},
            {"a": "1", "b": {"y": [1, 2], "x": 1}, "c": "s"},
            {"a": 0.0, "b": {"y": [1, 2, 3], "x": 1}, "c": "s"},
            {"a": -0.0, "b": {"y": [[1], {"k": None}], "x": 1}, "c": "true"},
            {"c": "true", "a": -0.0, "b": {}},
            {"b": {"x": {"deep": 1}}, "z": []},
            {"b": {"x": {"deep": 2}}, "z": [None]},
            {"b": {"x": {"deep": 2}}, "z": [None]}]
    for i, d in enumerate(docs):
        assert to_yaml(d, reuse="test") == OmegaConf.to_yaml(d), i
        cfg = OmegaConf.create(d)
        assert to_yaml(cfg, reuse="test-cfg") == OmegaConf.to_yaml(cfg), i
