#!/usr/bin/env python3
"""What kill -9 costs: one job rendered by two single-thread workers, once without
faults and once while one worker is killed with SIGKILL N times (restarted each time), and
optionally while the coordinator is killed and restarted on its state. Prints the wall time
of each, the overhead, and checks that every faulty run gave the fault-free image. Not a
test: it asserts nothing about time.

  bench/farm/kill_bench.py --bin build/bin [--kills 20] [--coordinator-kills 3]

Reuses the process management of tests/integration/farm_harness.py.
"""
import argparse
import os
import random
import shutil
import signal
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(REPO, "tests", "integration"))
import farm_harness  # noqa: E402


def run(name, args, kills, coord_kills, seed):
    f = farm_harness.Farm(name, ttl_ms=1000)
    f.coord_args = ["--checkpoint-seconds", "2"]
    f.coord.send_signal(signal.SIGTERM)
    f.coord.wait(timeout=15)
    f.start_coordinator(f.addr)
    try:
        f.start_worker("w1", threads=1)
        f.start_worker("w2", threads=1)
        t0 = time.time()
        job, _ = f.submit(args.scene, "--spp", args.spp, "--pass-spp", args.pass_spp, "--tile",
                          args.tile, "--seed", 5, "--integrator", args.integrator)
        rnd = random.Random(seed)
        done_kills = done_coord = 0
        plan = ["w"] * kills + ["c"] * coord_kills
        rnd.shuffle(plan)
        for what in plan:
            time.sleep(rnd.uniform(0.3, 0.8))
            if f.job(job)["state"] == "done":
                break
            if what == "w":
                p = f.workers["w2"][0]
                p.kill()
                p.wait(timeout=10)
                f.start_worker("w2", threads=1)
                done_kills += 1
            else:
                f.coord.kill()
                f.coord.wait(timeout=10)
                f.start_coordinator(f.addr)
                done_coord += 1
        f.wait_state(job, ["done"], timeout=3600)
        wall = time.time() - t0
        out = f.path("out.exr")
        f.tessera("fetch", job, "-o", out, check_rc=0)
        info = f.job(job)
        f.stop()
        return wall, out, done_kills, done_coord, info
    except farm_harness.Failure:
        f.dump_logs()
        raise
    finally:
        farm_harness.kill_all()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(REPO, "build", "bin"))
    ap.add_argument("--scene", default=os.path.join(REPO, "scenes", "cbox", "cbox-diffuse.xml"))
    ap.add_argument("--integrator", default="direct_mis")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--pass-spp", type=int, default=8)
    ap.add_argument("--tile", type=int, default=32)
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--coordinator-kills", type=int, default=0)
    ap.add_argument("--work", default=os.path.join(REPO, "build", "bench-kill"))
    a = ap.parse_args()
    shutil.rmtree(a.work, ignore_errors=True)
    farm_harness.ARGS = argparse.Namespace(bin=a.bin, work=a.work)
    clean_wall, clean, _, _, clean_info = run("clean", a, 0, 0, 1)
    wall, out, k, ck, info = run("faulty", a, a.kills, a.coordinator_kills, 2)
    f = farm_harness.Farm("compare", start=False)
    farm_harness.same_image(f, out, clean)
    print("job: %s %s, %d spp in passes of %d, %d units, 2 single-thread workers" %
          (os.path.basename(a.scene), a.integrator, a.spp, a.pass_spp, info["units_total"]))
    print("fault-free: %.2f s wall" % clean_wall)
    print("with %d worker kills and %d coordinator kills: %.2f s wall (%+.1f%%), "
          "%d late results dropped; image identical to the fault-free one" %
          (k, ck, wall, 100 * (wall / clean_wall - 1), info["duplicates_dropped"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
