"""navexp's Hydra sweeper (``hydra/sweeper=navexp_basic``), found by Hydra's plugin scan."""
