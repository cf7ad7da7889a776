"""``python -m navexp.replay``: see :mod:`navexp.replay.replay`."""
import sys

from .replay import main

sys.exit(main())
