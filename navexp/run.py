"""Entry point: ``python -m navexp.run [overrides]``, ``python -m navexp.run -m <sweep>``, or the ``navexp`` command."""
import hydra

from navexp.app import run_task
from navexp.paths import config_dir


@hydra.main(version_base="1.3", config_path=config_dir(), config_name="config")
def main(cfg):
    return run_task(cfg)


if __name__ == "__main__":
    main()
