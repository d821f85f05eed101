"""A stand-in speaking METEOR's stdio protocol, for process-management tests (restart, timeout).

``SCORE ||| refs ||| hyp`` -> a stats line; ``EVAL ||| s1 ||| s2`` -> one score per item, then
the total. ``SCORE`` on a hypothesis ``die`` exits; ``hang`` sleeps forever.
"""

import sys
import time

for line in sys.stdin:
    parts = line.rstrip("\n").split(" ||| ")
    if parts[0] == "SCORE":
        if parts[-1] == "die":
            sys.exit(3)
        if parts[-1] == "hang":
            time.sleep(3600)
        sys.stdout.write(f"{len(parts[-1].split())}\n")
    elif parts[0] == "EVAL":
        lengths = [float(x) for x in parts[1:]]
        for x in lengths:
            sys.stdout.write(f"{x / 10}\n")
        sys.stdout.write(f"{sum(lengths) / 10}\n")
    sys.stdout.flush()
