# Logging of a navexp run: the run's lines (start, plan, timings, status) go to run.log in the run folder;
# the console shows warnings and errors only (the one-line result is printed by navexp.app.task).
version: 1
formatters:
  simple:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stderr
    level: WARNING
  file:
    class: logging.FileHandler
    formatter: simple
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
loggers:
  navexp:  # the run's own lines: run.log only (the console gets the one-line result from print)
    level: INFO
    handlers: [file]
    propagate: false
root:
  level: INFO
  handlers: [console, file]
disable_existing_loggers: false
