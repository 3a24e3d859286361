#!/usr/bin/env python3
"""The pallet batch of docs/wbc.md, docs/replanning.md and docs/main_job.md: N tasks of a seed,
each walked with `stride run`, two at a time; one line per walk and the count of successes.

usage: sim/pallet_batch.py ENV INIT N SEED [more stride run options]
  ENV   single_pallet or double_pallet;  INIT  learned or heuristic
Tasks: Python's random.Random(SEED), X uniform in -1.5..-0.5 m, Y in +-0.6 m, YAW in +-0.45 rad,
each rounded to 3 decimals, in that order. The binary: $STRIDE_BIN, else build/stride.
"""
import concurrent.futures
import json
import os
import random
import subprocess
import sys
import tempfile


def main():
    if len(sys.argv) < 5:
        sys.exit(__doc__)
    env, init, n, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    extra = sys.argv[5:]
    binary = os.environ.get("STRIDE_BIN", os.path.join(os.path.dirname(__file__), "..", "build", "stride"))
    rng = random.Random(seed)
    tasks = [tuple(round(rng.uniform(lo, hi), 3) for lo, hi in ((-1.5, -0.5), (-0.6, 0.6), (-0.45, 0.45)))
             for _ in range(n)]
    root = tempfile.mkdtemp(prefix="pallet_batch_")

    def walk(task):
        cmd = [binary, "run", "--scenario", env, "--init", init, "--task", "%g,%g,%g" % task,
               "--duration", "13", "--json", "--log-root", root] + extra
        p = subprocess.run(cmd, capture_output=True, text=True)
        try:
            d = json.loads(p.stdout)
        except ValueError:
            return task, False, "error: " + p.stderr.strip()[-160:]
        fault = ["%s %s %.1f s" % (f["kind"], f.get("joint", ""), f["detected_at_s"]) for f in d["faults"]][:1]
        return task, d["success"], "%s feet_on_top %s %s" % (d["failure"] or "-", d["feet_on_top"], " ".join(fault))

    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        results = list(pool.map(walk, tasks))
    for task, ok, what in results:
        print("%g,%g,%g" % task, "success" if ok else "failed", what)
    print("SUCCESS %d of %d (runs in %s)" % (sum(ok for _, ok, _ in results), len(results), root))


if __name__ == "__main__":
    main()
