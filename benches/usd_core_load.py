"""Pixar's usd-core opening and reading the stages bake's `bench load` reads, for context beside
it (run by benches/usd-load.sh when `sh ../shared/peers/setup.sh usd` has installed it).

Per file and round: `Usd.Stage.Open` (C++; a .usdc's values are read lazily, so this is a lower
bound of what reading costs), then every attribute of every prim read at its first time sample
or default and every relationship's targets (what a loader asks for; through Python, whose
per-call overhead inflates it). The stage is released between rounds, so each open parses again.
Prints JSON: {file: {"open_best_s": .., "read_all_best_s": .., "attributes": ..}}.

    python benches/usd_core_load.py ROUNDS FILE...
"""
import json
import sys
import time

from pxr import Usd


def load(path):
    t0 = time.perf_counter()
    stage = Usd.Stage.Open(path)
    t1 = time.perf_counter()
    n = 0
    for prim in stage.Traverse():
        for attr in prim.GetAttributes():
            times = attr.GetTimeSamples()
            attr.Get(times[0]) if times else attr.Get()
            n += 1
        for rel in prim.GetRelationships():
            rel.GetTargets()
    t2 = time.perf_counter()
    del stage
    return t1 - t0, t2 - t0, n


rounds = int(sys.argv[1])
out = {}
for f in sys.argv[2:]:
    load(f)  # unmeasured: the plugin registry and schema loading on first use
    runs = [load(f) for _ in range(rounds)]
    out[f] = {
        "open_best_s": min(r[0] for r in runs),
        "read_all_best_s": min(r[1] for r in runs),
        "attributes": runs[0][2],
    }
print(json.dumps(out))
