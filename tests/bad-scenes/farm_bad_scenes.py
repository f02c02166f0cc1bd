#!/usr/bin/env python3
"""Bad scenes through a farm (label `integration`): a coordinator and one worker on
127.0.0.1, a handful of the malformed scenes of cases/ submitted with --no-validate so that
only the worker parses them. Each must end as a failed job whose error carries the worker's
message and FILE:LINE from cases.tsv; the worker and the coordinator must stay up (a good scene
renders afterwards on the same worker) and exit cleanly on SIGTERM.

Reuses the Farm driver of tests/integration/farm_harness.py. Python standard library only.
"""
import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "integration"))
import farm_harness  # noqa: E402
from farm_harness import Failure, check  # noqa: E402

# Valid XML whose referenced files exist (the client reads both even unchecked), and whose
# error only a full parse finds: plugin, parameter, transform, mesh and structure errors.
CASES = ["unknown-bsdf", "fov-nan", "matrix-singular", "diffuse-albedo-negative",
         "deeply-nested-objects", "two-cameras", "obj-index-out-of-range", "obj-only-degenerate",
         "obj-binary-garbage"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--cases", required=True)
    ap.add_argument("--list", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()
    farm_harness.ARGS = argparse.Namespace(bin=args.bin, work=args.work)
    expected = {}
    for line in open(args.list):
        if line.startswith("#") or not line.strip():
            continue
        scene, where, lineno, frag = (line.rstrip("\n").split("\t") + [""])[:4]
        expected[scene] = (where, int(lineno), frag)

    # One attempt per unit: the error is deterministic, retries would only repeat it.
    f = farm_harness.Farm("bad_scenes", max_attempts=1)
    t0 = time.time()
    try:
        f.start_worker("w1", threads=1)
        for name in CASES:
            where, lineno, frag = expected[name + ".xml"]
            r = f.tessera("submit", os.path.join(args.cases, name + ".xml"), "--no-validate",
                          "--spp", 1, "--wait")
            check(r.returncode == 1, "%s: submit --wait exited %d (expected 1, a failed job)\n%s"
                  % (name, r.returncode, r.stderr))
            loc = "%s:%d:" % (where, lineno)
            check(loc in r.stderr and frag in r.stderr,
                  "%s: the job's error lacks %r or %r: %r" % (name, loc, frag, r.stderr))
            job = r.stdout.strip().splitlines()[0]
            check(f.job(job)["state"] == "failed", "%s: job %s is not failed" % (name, job))
            p, _ = f.workers["w1"]
            check(p.poll() is None, "%s: the worker exited (%s)" % (name, p.returncode))
            check(f.coord.poll() is None, "%s: the coordinator exited" % name)
            print("ok %-28s %s" % (name, r.stderr.strip().splitlines()[-1][:160]))
        # Still serving: a good scene completes on the same worker.
        f.submit(os.path.join(args.cases, "good.xml"), "--spp", 1, "-o", f.path("good.exr"),
                 wait=True)
        check(os.path.exists(f.path("good.exr")), "no image for the good scene")
        f.stop()
    except Failure as e:
        print("FAIL:", e)
        f.dump_logs()
        return 1
    finally:
        farm_harness.kill_all()
    print("PASS bad scenes through the farm (%d cases, %.1f s)" % (len(CASES), time.time() - t0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
