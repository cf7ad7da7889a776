"""Time Hydra's parse of one list override of n elements, with Hydra 1.3's own list visitor (quadratic: it looks
up the i-th element from the first child each time) and with navexp's one-pass visitor
(navexp.app.overrides.linear_list_parsing, installed when navexp.app.overrides is imported).

    python benchmarks/bench_override_lists.py [n ...]      (default: 500 1000 2000 10000)

Prints seconds per parse for each n and visitor; the elements parsed are checked equal.
"""
from __future__ import annotations

import sys
import time


def main(sizes):
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.overrides_visitor import HydraOverrideVisitor

    hydras = HydraOverrideVisitor.visitListContainer
    import navexp.app.overrides  # noqa: F401 - installs the one-pass visitor

    linear = HydraOverrideVisitor.visitListContainer
    assert linear is not hydras
    parser = OverridesParser.create()
    for n in sizes:
        line = "tags=[" + ",".join(f"a{i}" for i in range(n)) + "]"
        row = [f"n = {n:6d}"]
        values = []
        for name, visit in (("hydra's visitor", hydras), ("one-pass visitor", linear)):
            HydraOverrideVisitor.visitListContainer = visit
            t0 = time.perf_counter()
            values.append(parser.parse_overrides([line])[0].value())
            row.append(f"{name}: {time.perf_counter() - t0:7.2f} s")
        HydraOverrideVisitor.visitListContainer = linear
        assert values[0] == values[1] == [f"a{i}" for i in range(n)]
        print("  ".join(row), flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [500, 1000, 2000, 10000])
