"""navexp's Hydra plugins: found by Hydra's own scan from a non-editable install; the fast composition is
Hydra's composition; job folder names stay short."""
import json
import os
import subprocess
import sys
import sysconfig

import pytest
import yaml

from conftest import REPO, SHORT, slow_except

DISCOVER = """
import json, sys
from hydra.core.plugins import Plugins
from hydra.plugins.launcher import Launcher
from hydra.plugins.sweeper import Sweeper
from hydra.core.config_store import ConfigStore
found = {}
for kind in (Launcher, Sweeper):
    for p in Plugins.instance().discover(kind):
        found[p.__module__ + "." + p.__name__] = sys.modules[p.__module__].__file__
repo = ConfigStore.instance().repo["hydra"]
groups = {g: sorted(k[:-5] for k in repo[g]) for g in ("launcher", "sweeper")}
import navexp, hydra_plugins
print(json.dumps({"found": found, "groups": groups, "navexp": navexp.__file__,
                  "alias": "navexp.launcher" in sys.modules,
                  "path": list(hydra_plugins.__path__)}))
"""


@pytest.mark.slow
def test_plugins_discovered_by_hydras_scan_from_a_non_editable_install(tmp_path):
    """Build and install navexp (not editable) into a folder, then in a fresh interpreter that sees only that
    folder and the dependencies (no site processing: the development venv's editable finder is not active, and
    the working folder is not the repository), Hydra's scan lists the launchers and the sweeper."""
    target = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                        "--target", str(target), str(REPO)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert not (target / "hydra_plugins" / "__init__.py").exists()  # a namespace package, as Hydra's own plugins
    deps = sysconfig.get_paths()["purelib"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["PYTHONPATH"] = os.pathsep.join([str(target), deps])
    r = subprocess.run([sys.executable, "-S", "-c", DISCOVER], cwd=tmp_path, capture_output=True, text=True,
                       timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["navexp"].startswith(str(target))  # the installed copy, not the repository
    assert not got["alias"]
    ours = {"hydra_plugins.navexp_launcher.navexp_launcher.NavexpLauncher",
            "hydra_plugins.navexp_launcher.slurm_launcher.NavexpSlurmLauncher",
            "hydra_plugins.navexp_launcher.slurm_launcher.NavexpSubmititLocalLauncher",
            "hydra_plugins.navexp_sweeper.navexp_sweeper.NavexpBasicSweeper"}
    assert ours <= set(got["found"]), got["found"]
    for name in ours:
        assert got["found"][name].startswith(str(target)), (name, got["found"][name])
    # Hydra's own plugins, from the dependencies' folder, share the namespace
    assert "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher" in got["found"]
    assert {"navexp_local", "navexp_slurm", "navexp_submitit_local"} <= set(got["groups"]["launcher"])
    assert "navexp_basic" in got["groups"]["sweeper"]


def test_no_private_registration_left():
    """The plugins are registered by Hydra's scan only: no sys.modules alias, no write into Plugins' dicts."""
    for f in list((REPO / "navexp").rglob("*.py")) + list((REPO / "hydra_plugins").rglob("*.py")):
        text = f.read_text()
        assert "class_name_to_class" not in text, f
        assert "sys.modules[" not in text or f.name == "_compose.py", f


CASES = [
    [],
    ["seed=3"],
    ["avoider=plain", "tracker=pd", "seed=2", "rule1=false"],
    ["experiment=fig14_rule1", "env.layout.kind=field", "env.layout.seed=4", "avoider=emotional", "seed=1"],
    [*SHORT, "tracker.k1=2.5", "tracker=rbf_lms", "seed=7"],  # a value override before its group
    ["env=empty", "env.t_max_s=3", "planner=straight", "hydra/launcher=basic"],
    ["env.obstacles=[{circles:[[1.0,1.0,0.1]]}]", "log.enabled=false"],
]


@pytest.mark.parametrize("job", slow_except("job", CASES, lambda c: c == []), ids=lambda c: " ".join(c)[:40] or "none")
def test_fast_composition_is_hydras_composition(job):
    """The launchers' JobComposer gives, node for node, the config Hydra's load_sweep_config gives (hydra node
    included; its private helpers `_apply_overrides_to_config` and `get_overrides_dirname` are pinned by this)."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    import navexp.app.task  # noqa: F401 - the schemas
    from hydra_plugins.navexp_launcher._compose import JobComposer

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cl = GlobalHydra.instance().config_loader()
        master = cl.load_configuration("config", ["hydra.sweep.dir=/tmp/x", "seed=0"], RunMode.MULTIRUN)
        composer = JobComposer(cl, master)
        for _ in range(2):  # second time from the cached template
            a = cl.load_sweep_config(master, list(job))
            b = composer.compose(job)
            assert OmegaConf.to_yaml(a) == OmegaConf.to_yaml(b)
            assert OmegaConf.to_yaml(a, resolve=False) == OmegaConf.to_yaml(b, resolve=False)
            assert OmegaConf.is_struct(a) == OmegaConf.is_struct(b)
            assert OmegaConf.is_readonly(a.hydra) == OmegaConf.is_readonly(b.hydra)
            task_a = OmegaConf.to_container(OmegaConf.masked_copy(a, [k for k in a if k != "hydra"]), resolve=True)
            task_b = OmegaConf.to_container(OmegaConf.masked_copy(b, [k for k in b if k != "hydra"]), resolve=True)
            assert task_a == task_b
        assert composer.full_compositions <= 1  # one template for this group choice


def test_fast_composition_refuses_what_hydra_refuses():
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import ConfigCompositionException
    from hydra.types import RunMode

    import navexp.app.task  # noqa: F401
    from hydra_plugins.navexp_launcher._compose import JobComposer

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cl = GlobalHydra.instance().config_loader()
        master = cl.load_configuration("config", [], RunMode.MULTIRUN)
        composer = JobComposer(cl, master)
        for bad in (["tracker.k1=abc"], ["no_such_key=1"], ["avoider=no_such_option"]):
            with pytest.raises(ConfigCompositionException) as hydra_e:
                cl.load_sweep_config(master, bad)
            with pytest.raises(ConfigCompositionException) as ours:
                composer.compose(bad)
            assert str(ours.value) == str(hydra_e.value)


def test_job_dir_name_short_kept_long_hashed():
    from navexp.app.jobdir import MAX_BYTES, job_dir_name

    assert job_dir_name("seed=3,tracker=pd") == "seed=3,tracker=pd"
    long_a = ",".join(f"tracker.k{i}=1.2345678{i}" for i in range(30))
    long_b = long_a[:-1] + ("0" if long_a[-1] != "0" else "1")  # differs in the last byte only
    na, nb = job_dir_name(long_a), job_dir_name(long_b)
    assert len(na.encode()) <= MAX_BYTES and len(nb.encode()) <= MAX_BYTES
    assert na != nb and na == job_dir_name(long_a)  # unique, and the same on a rerun
    assert na.startswith(long_a[:100])  # still readable
    multi = "é" * 300  # a cut never splits a character
    assert len(job_dir_name(multi).encode()) <= MAX_BYTES
    job_dir_name(multi).encode().decode("utf-8")


@pytest.mark.slow
def test_sweep_with_many_overrides_gets_a_short_folder(cli):
    """14+ overrides used to crash with 'File name too long'; the full overrides stay in summary and .hydra/."""
    many = ["tracker.k1=10.000000000001", "tracker.k2=64.000000000001", "tracker.k3=16.000000000002",
            "tracker.kP=1.000000000003", "tracker.kD=0.500000000004", "env.goal_tolerance=0.0300000001",
            "env.t_max_s=60.0000000001", "log.viz_every=20", "log.flush_every=80", "planner.train_seed=0",
            "avoider.K=0.7000000001", "env.substeps=4"]  # + SHORT + seed: 15
    sweep = cli.cwd / "runs" / "many"
    r = cli("-m", *SHORT, *many, "seed=0,1", f"hydra.sweep.dir={sweep}")
    assert r.returncode == 0, r.stderr
    runs = sorted(p.parent for p in sweep.glob("*/summary.json"))
    assert len(runs) == 2
    for d in runs:
        assert len(d.name.encode()) <= 200 and "~" in d.name
        s = json.loads((d / "summary.json").read_text())
        assert s["status"] == "ok" and set(many) <= set(s["overrides"])
        assert set(many) <= set(yaml.safe_load((d / ".hydra" / "overrides.yaml").read_text()))
    # a rerun finds the same folders (skip-completed)
    r = cli("-m", *SHORT, *many, "seed=0,1", f"hydra.sweep.dir={sweep}")
    assert r.returncode == 0 and r.stdout.count("skipped, already finished") == 2, r.stdout + r.stderr


@pytest.mark.slow
def test_dot_hydra_files_identical_to_hydras_basic_launcher(cli):
    """navexp_local's fast composition + Hydra's run_job write the same .hydra/ files as the basic launcher."""
    grid = [*SHORT, "env.t_max_s=0.5", "avoider=plain,emotional", "seed=0,1"]
    out = {}
    for launcher in ("basic", "navexp_local"):
        sweep = cli.cwd / launcher
        extra = ["hydra.launcher.n_jobs=2"] if launcher != "basic" else []
        r = cli("-m", *grid, f"hydra/launcher={launcher}", f"hydra.sweep.dir={cli.cwd / 'same'}", *extra)
        assert r.returncode == 0, r.stderr
        files = {}
        for p in sorted((cli.cwd / "same").glob("*/.hydra/*.yaml")):
            files[str(p.relative_to(cli.cwd / "same"))] = p.read_text()
        out[launcher] = files
        (cli.cwd / "same").rename(sweep)
    assert len(out["basic"]) == 12
    assert out["basic"].keys() == out["navexp_local"].keys()
    for k in out["basic"]:
        a, b = out["basic"][k], out["navexp_local"][k]
        if k.endswith("hydra.yaml"):  # the launcher's own node, choice and job id differ, as they must
            a = _drop_launcher(a)
            b = _drop_launcher(b)
        assert a == b, k


def _drop_launcher(text: str) -> str:
    d = yaml.safe_load(text)
    d["hydra"].pop("launcher")
    d["hydra"]["job"].pop("id")  # each launcher's own convention: basic "2", joblib and navexp_local "run_2"
    d["hydra"]["runtime"]["choices"].pop("hydra/launcher")
    d["hydra"]["overrides"]["hydra"] = [o for o in d["hydra"]["overrides"]["hydra"]
                                        if not o.startswith(("hydra/launcher", "hydra.launcher"))]
    d["hydra"]["job"]["config"]["override_dirname"]["exclude_keys"].sort()
    return yaml.safe_dump(d)


def test_plugins_discovered_in_a_fresh_process_of_this_install(tmp_path):
    """The install the tests run in (editable in development): setuptools' editable finder once left only a path
    hook on the hydra_plugins namespace, which Hydra's scan cannot list (pyproject lists hydra_plugins for that)."""
    r = subprocess.run([sys.executable, "-c", DISCOVER], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"hydra_plugins.navexp_launcher.navexp_launcher.NavexpLauncher",
            "hydra_plugins.navexp_sweeper.navexp_sweeper.NavexpBasicSweeper"} <= set(got["found"])
    assert not got["alias"]


LEAN_CASES = CASES + [
    ["seed=5", "hydra.sweep.subdir=job${hydra:job.num}_${seed}"],  # ${hydra:...} in the folder name
    ["seed=6", "hydra.job.chdir=true"],
    ["seed=8", "hydra.output_subdir=null"],
    ["seed=9", "+hydra.job.env_set.NAVEXP_TEST_ENV_SET=abc"],
]


@pytest.mark.parametrize("job", slow_except("job", LEAN_CASES, lambda c: c in ([], ["seed=6", "hydra.job.chdir=true"])),
                         ids=lambda c: " ".join(c)[:40] or "none")
def test_lean_job_runs_the_job_as_hydras_run_job(job, tmp_path):
    """hydra.launcher.lean_jobs (navexp's run_job_lean) hands the task the same config, sets the same
    HydraConfig, writes the same .hydra/ bytes and log file, returns the same JobReturn and restores HydraConfig
    and the working folder, as Hydra's run_job (the launchers' other path) on the same composed job."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.utils import run_job, setup_globals
    from hydra.types import HydraContext, RunMode
    from hydra._internal.callbacks import Callbacks
    from omegaconf import OmegaConf, open_dict

    import navexp.app.task  # noqa: F401 - the schemas
    from hydra_plugins.navexp_launcher._compose import JobComposer
    from hydra_plugins.navexp_launcher._run import run_job_lean

    seen = {}

    def task(cfg):
        hc = HydraConfig.get()
        seen[mode] = {
            "cfg": OmegaConf.to_yaml(cfg), "resolved": OmegaConf.to_yaml(cfg, resolve=True),
            "type": type(OmegaConf.to_object(cfg)).__name__, "struct": OmegaConf.is_struct(cfg),
            "readonly": OmegaConf.is_readonly(cfg), "hydra_in_task": "hydra" in cfg,
            "hc": OmegaConf.to_yaml(hc), "hc_resolved": OmegaConf.to_yaml(hc.runtime, resolve=True),
            "hc_readonly": OmegaConf.is_readonly(hc), "cwd": os.getcwd(),
            "env": os.environ.get("NAVEXP_TEST_ENV_SET")}
        return {"status": "ok"}

    cwd0 = os.getcwd()
    setup_globals()
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cl = GlobalHydra.instance().config_loader()
        sweep = tmp_path / "sweep"
        master = cl.load_configuration("config", [f"hydra.sweep.dir={sweep}", "seed=0"], RunMode.MULTIRUN)
        HydraConfig.instance().set_config(master)
        before = HydraConfig.instance().cfg
        ctx = HydraContext(config_loader=cl, callbacks=Callbacks(master))
        composer = JobComposer(cl, master)
        files, rets = {}, {}
        for mode in ("run_job", "lean"):
            cfg, task_cfg = composer.compose_pair(job)  # (the launchers' call: the task's config made beside)
            with open_dict(cfg):
                cfg.hydra.job.id, cfg.hydra.job.num = "navexp_run_3", 3
            if mode == "lean":
                # the task's config unpickled beside the job's, unless the job takes Hydra's full path (+key)
                assert (task_cfg is None) == any(o.startswith("+") for o in job)
                ret = run_job_lean(ctx, cfg, task, task_cfg=task_cfg)
            else:
                HydraConfig.instance().set_config(cfg)
                ret = run_job(hydra_context=ctx, config=cfg, task_function=task, job_dir_key="hydra.sweep.dir",
                              job_subdir_key="hydra.sweep.subdir")
            assert HydraConfig.instance().cfg is before or mode == "run_job"
            HydraConfig.instance().cfg = before
            assert os.getcwd() == cwd0
            rets[mode] = {"overrides": ret.overrides, "status": ret.status, "value": ret.return_value,
                          "working_dir": ret.working_dir, "task_name": ret.task_name,
                          "hydra_cfg": OmegaConf.to_yaml(ret.hydra_cfg), "cfg": OmegaConf.to_yaml(ret.cfg)}
            files[mode] = {str(p.relative_to(sweep)): p.read_bytes() for p in sorted(sweep.rglob("*")) if p.is_file()}
            os.rename(sweep, tmp_path / mode)
    assert seen["run_job"] == seen["lean"]
    assert rets["run_job"] == rets["lean"]
    assert files["run_job"] == files["lean"]
    assert files["lean"], "the job wrote nothing"
    if "hydra.output_subdir=null" not in job:
        assert any(k.endswith(".hydra/config.yaml") for k in files["lean"])


def test_templates_are_copied_by_unpickling_when_that_round_trips():
    """A shipped config's template is kept pickled (the fast copy test_fast_composition_is_hydras_composition then
    checks against Hydra); a config whose schema class cannot be pickled by reference is deep copied instead."""
    import dataclasses

    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    import navexp.app.task  # noqa: F401
    from hydra_plugins.navexp_launcher._compose import JobComposer, _pickled

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cl = GlobalHydra.instance().config_loader()
        master = cl.load_configuration("config", [], RunMode.MULTIRUN)
        composer = JobComposer(cl, master)
        composer.compose(["experiment=fig14_rule1", "seed=1"])
        assert list(composer._blobs.values()) and all(b is not None for b in composer._blobs.values())

    @dataclasses.dataclass
    class Local:  # defined in a function: pickle cannot find it by name
        x: int = 1

    cfg = OmegaConf.create({"a": OmegaConf.structured(Local), "hydra": {"k": 1}})
    assert _pickled(cfg) is None


def test_every_job_of_a_sweep_composed_as_hydra_composes_it():
    """navexp_local's path for a whole sweep (group and value overrides crossed): the templates made up front
    (``prepare``, as the launcher does before its workers fork; none composed afterwards), then for every job the
    job's config and the task's config made beside it (``compose_pair``) give the text of Hydra's own
    composition (``load_sweep_config``) in ``.hydra/config.yaml`` (resolved or not) and ``.hydra/hydra.yaml``."""
    import copy
    import itertools

    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode
    from omegaconf import OmegaConf, open_dict

    import navexp.app.task  # noqa: F401 - the schemas
    from hydra_plugins.navexp_launcher._compose import JobComposer
    from navexp.app.yamldump import to_yaml

    grid = [["experiment=fig14_rule1"], ["env.layout.kind=field"], ["avoider=plain", "avoider=emotional"],
            ["tracker=pd", "tracker=rbf_rls", "tracker=oracle"], ["rule1=true", "rule1=false"], ["seed=3"]]
    batch = [list(job) for job in itertools.product(*grid)]
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cl = GlobalHydra.instance().config_loader()
        master = cl.load_configuration("config", ["hydra.sweep.dir=/tmp/x"], RunMode.MULTIRUN)
        composer = JobComposer(cl, master)
        composer.prepare(batch)
        assert composer.full_compositions == 6  # one per (avoider, tracker) choice
        n = 0
        for job in batch:
            hydras = cl.load_sweep_config(master, list(job))
            theirs_task = copy.deepcopy(hydras)  # as run_job makes the task's config
            with open_dict(theirs_task):
                del theirs_task["hydra"]
            cfg, task = composer.compose_pair(job)
            assert task is not None
            for resolve in (False, True):
                assert to_yaml(task, resolve=resolve) == to_yaml(theirs_task, resolve=resolve), job
            # (hydra.yaml is written unresolved: the node resolves only once the job's output folder is set)
            assert to_yaml(OmegaConf.masked_copy(cfg, ["hydra"])) == to_yaml(OmegaConf.masked_copy(hydras, ["hydra"]))
            # the worker's dumps, entry by entry with the previous job's entries kept (the same slots as
            # run_job_lean, jobs in a row as a worker runs them), against the text Hydra's run_job writes
            # (OmegaConf.save: OmegaConf's own emitter) for Hydra's composition, the job's number set as both set it
            for c in (cfg, hydras):
                with open_dict(c):
                    c.hydra.job.id, c.hydra.job.num = f"{c.hydra.job.name}_{n}", n
            n += 1
            assert to_yaml(task, reuse="config.yaml") == OmegaConf.to_yaml(theirs_task), job
            assert (to_yaml(OmegaConf.masked_copy(cfg, ["hydra"]), reuse="hydra.yaml")
                    == OmegaConf.to_yaml(OmegaConf.masked_copy(hydras, ["hydra"]))), job
            assert (to_yaml(OmegaConf.to_container(task, resolve=True), reuse="run.mcap")  # (whole: test_yamldump)
                    == to_yaml(OmegaConf.to_container(theirs_task, resolve=True))), job
            assert type(OmegaConf.to_object(task)) is type(OmegaConf.to_object(theirs_task))
            assert OmegaConf.is_struct(task) == OmegaConf.is_struct(theirs_task)
        assert composer.full_compositions == 6  # no job composed from scratch
