"""Entry point: ``python -m navexp.run [overrides]`` or ``python -m navexp.run -m <sweep>``."""
import hydra

from navexp.app import cli, run_task


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg):
    return run_task(cfg)


if __name__ == "__main__":
    cli(main)  # invalid input: one line, exit 2; a crash: exit 1
