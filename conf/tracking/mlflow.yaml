# @package _global_
# tracking=mlflow: each finished job becomes an MLflow run (navexp/app/mlflow_mirror.py, a Hydra callback run after the job;
# needs `pip install -e '.[mlflow]'`). Params: the overrides and key config; metrics: the summary's; tags: experiment,
# status, git commit, config hash, sweep folder and the user's `tags`; artifacts: summary.json (run.mcap with
# tracking.log_mcap=true). A job skipped as already finished is not mirrored again. If mirroring fails (server down,
# mlflow missing) the job still completes and its summary.json says so under "tracking".
#   python -m navexp.run -m tracking=mlflow 'seed=range(4)'                       # into sqlite:///runs/mlflow.db
#   python -m navexp.run -m tracking=mlflow tracking.uri=http://127.0.0.1:5000 'seed=range(4)'
tracking:
  backend: mlflow
  uri: null            # null = sqlite:///runs/mlflow.db (relative to the folder you run from)
  experiment: navexp
  log_mcap: false
  timeout_s: 10.0
hydra:
  callbacks:
    navexp_mlflow:
      _target_: navexp.app.mlflow_mirror.MlflowCallback
