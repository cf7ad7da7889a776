"""Hydra's launcher conformance suites (``hydra.test_utils.launcher_common_tests``) run against navexp's
launchers, as Hydra's official plugins run them in their own tests (e.g. hydra_joblib_launcher's
``tests/test_joblib_launcher.py``): ``LauncherTestSuite`` (sweeps of Hydra's test app through the Launcher API;
``JobReturn.cfg``, ``hydra_cfg``, ``overrides``, ``working_dir``, ``status``, ``return_value`` and the job
folders checked) and ``IntegrationTestSuite`` (Hydra apps started as subprocesses with the launcher).
docs/running.md#launcher-contract.

What CI runs (docs/running.md#launcher-contract): both suites whole for navexp_local (its LauncherTestSuite in
the fast lane); for navexp_submitit_local four LauncherTestSuite cases (one job, two jobs, a custom resolver, a
bad key: every JobReturn field, the folders, the task's own return value) and one integration case; for
navexp_slurm (a real cluster: scripts/slurm_local.sh up; skipped without one, FAILS under CI=true) the first
three of those, each Slurm job costing seconds of scheduling. All 37 cases of both suites were run against
the three launchers once (2026-12-24) and passed."""
import os

import pytest
from hydra.test_utils.launcher_common_tests import IntegrationTestSuite, LauncherTestSuite

@pytest.fixture(autouse=True)
def _version_base_as_in_a_fresh_process():
    """The suites expect Hydra's state of a fresh process (as in Hydra's own test runs): no version_base set yet,
    so hydra.job.chdir defaults to true. navexp's in-process tests before them set it to 1.3 (a singleton,
    which the suites' hydra_restore_singletons restores only after each case); restored here afterwards."""
    from hydra.version import VersionBase  # noqa: PLC0415

    before = VersionBase.instance()
    fresh = object.__new__(VersionBase)
    VersionBase.__init__(fresh)
    VersionBase.set_instance(fresh)
    yield
    VersionBase.set_instance(before)


LOCAL = ["hydra.launcher.n_jobs=2", "hydra.launcher.progress=none"]
SUBMITIT_LOCAL = ["hydra.launcher.progress=none", "hydra.launcher.timeout_min=5"]
SLURM = ["hydra.launcher.progress=none", "hydra.launcher.timeout_min=5", "hydra.launcher.mem_gb=1"]


@pytest.mark.parametrize("launcher_name, overrides", [("navexp_local", LOCAL)])
class TestNavexpLocal(LauncherTestSuite):
    pass


# the subsets below: the cases that read every JobReturn field and the folders; the rest of both suites
# exercises Hydra's composition, which the submitit launchers share with navexp_local (run whole above)
SUBSET_DROPPED = ("test_not_sweeping_hydra_overrides", "test_sweep_1_job_strict", "test_sweep_2_optimizers",
                  "test_sweep_over_unspecified_mandatory_default", "test_sweep_and_override")


@pytest.mark.slow
@pytest.mark.parametrize("launcher_name, overrides", [("navexp_submitit_local", SUBMITIT_LOCAL)])
class TestNavexpSubmititLocal(LauncherTestSuite):
    pass


for _name in SUBSET_DROPPED:
    setattr(TestNavexpSubmititLocal, _name, None)


def _integration(name, ovr):
    return ({"defaults": [{"override hydra/hydra_logging": "hydra_debug"},
                          {"override hydra/job_logging": "disabled"}]}, ["-m", f"hydra/launcher={name}", *ovr])


@pytest.mark.slow
@pytest.mark.parametrize("task_launcher_cfg, extra_flags", [_integration("navexp_local", LOCAL)])
class TestNavexpLocalIntegration(IntegrationTestSuite):
    pass


@pytest.mark.slow
@pytest.mark.parametrize("task_launcher_cfg, extra_flags", [_integration("navexp_submitit_local", SUBMITIT_LOCAL)])
class TestNavexpSubmititLocalIntegration(IntegrationTestSuite):
    # a subset (each case a Hydra app in a subprocess plus submitit's): an app's relative paths in its job
    test_custom_task_name = None
    test_custom_sweeper_run_workdir = None
    test_get_orig_dir_multirun = None


@pytest.fixture(scope="module")
def slurm_cluster():
    from test_slurm import _cluster_answers  # noqa: PLC0415

    why = _cluster_answers()
    if why:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but no Slurm cluster: {why} (.ci/run runs scripts/slurm_local.sh up)")
        pytest.skip(f"no Slurm cluster here ({why}); try: scripts/slurm_local.sh up")


@pytest.mark.slow
@pytest.mark.usefixtures("slurm_cluster")
@pytest.mark.parametrize("launcher_name, overrides", [("navexp_slurm", SLURM)])
class TestNavexpSlurm(LauncherTestSuite):
    test_sweep_1_job_strict_and_bad_key = None  # (a composition error: no Slurm job; covered above)


for _name in SUBSET_DROPPED:
    setattr(TestNavexpSlurm, _name, None)
