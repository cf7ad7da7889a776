"""Entry point: ``python -m navexp.run [overrides]``, ``python -m navexp.run -m <sweep>``, or the ``navexp`` command."""
import gc
import sys
from pathlib import Path

from navexp.app import signals

if __name__ == "__main__" or Path(sys.argv[0]).name == "navexp":  # the command line, not an import
    signals.catch_early()  # before Hydra and the rest are imported: a stop signal from now on only latches

import hydra  # noqa: E402

from navexp.app.task import cli, run_task  # noqa: E402
from navexp.app.paths import config_dir  # noqa: E402


@hydra.main(version_base="1.3", config_path=config_dir(), config_name="config")
def hydra_main(cfg):
    return run_task(cfg)


def main():
    """The command line (``navexp`` and ``python -m navexp.run``): invalid input prints one line and exits 2,
    a crash exits 1 (:func:`navexp.app.task.cli`)."""
    signals.catch_early()  # (done at import when run as the command)
    try:
        cli(hydra_main)
    finally:
        # the interpreter's final collection then skips every object alive now (Hydra, numba, the run's):
        # ~0.4 s CPU less at every exit, e.g. between a SIGTERM's closed log and the process's end
        gc.freeze()


if __name__ == "__main__":
    main()
