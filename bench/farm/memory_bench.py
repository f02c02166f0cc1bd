#!/usr/bin/env python3
"""The coordinator's memory under submit-and-cancel: its RSS (VmRSS, and the peak VmHWM)
after every cycle of
  A. a 16384x16384 job submitted at the default limits (refused by --max-memory),
  B. the same job with --max-memory raised above the machine's memory: accepted, cancelled
     before anything is merged (buffers are allocated at the first merge),
  C. a SIDE x SIDE job (default 4096) of which one worker merges UNITS units before it is
     cancelled (its merge so far goes to results/JOB.partial.exr, its buffers are freed).
Prints one JSON object. Not a test: it asserts nothing.

  bench/farm/memory_bench.py --bin build/bin [--cycles 10] [--side 4096] [--units 8]
"""
import argparse
import json
import os
import re
import shutil
import signal
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(REPO, "tests", "integration"))
import farm_harness  # noqa: E402
from procs import wait_until  # noqa: E402


def scene_of_size(f, side):
    """The integration tests' small scene at side x side, 1 spp."""
    src = os.path.join(REPO, "tests", "integration", "scenes", "small")
    dst = f.path("scene-%d" % side)
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst)
    p = os.path.join(dst, "small.xml")
    text = open(p).read()
    text = re.sub(r'name="width" value="\d+"', 'name="width" value="%d"' % side, text)
    text = re.sub(r'name="height" value="\d+"', 'name="height" value="%d"' % side, text)
    open(p, "w").write(text)
    return p


def rss(pid):
    out = {}
    for line in open("/proc/%d/status" % pid):
        k, _, v = line.partition(":")
        if k in ("VmRSS", "VmHWM"):
            out[k] = int(v.split()[0]) / 1024.0
    return out


def restart(f, *args):
    if f.coord.poll() is None:
        f.coord.send_signal(signal.SIGTERM)
        f.coord.wait(timeout=30)
    shutil.rmtree(f.path("state"), ignore_errors=True)
    f.coord_args = list(args)
    f.start_coordinator("127.0.0.1:0")
    time.sleep(0.5)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--work", default=os.path.join(REPO, "build", "bench-memory"))
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--side", type=int, default=4096)
    ap.add_argument("--units", type=int, default=8)
    a = ap.parse_args()
    farm_harness.ARGS = argparse.Namespace(bin=os.path.abspath(a.bin), work=os.path.abspath(a.work))
    f = farm_harness.Farm("memory", ttl_ms=15000)
    res = {}
    try:
        huge = scene_of_size(f, 16384)
        common = ["--spp", 1, "--pass-spp", 1, "--tile", 256]
        # A: refused at the default limits.
        restart(f)
        rows, refusal = [rss(f.coord.pid)], ""
        for _ in range(a.cycles):
            r = f.tessera("submit", huge, *common)
            refusal = (r.stderr.strip().splitlines() or [""])[-1]
            rows.append(rss(f.coord.pid))
        res["A_16384_default_limits"] = {"refusal": refusal, "rss_mib": rows}
        # B: accepted with the limit raised, cancelled before any merge.
        restart(f, "--max-memory", "64GiB")
        rows = [rss(f.coord.pid)]
        for _ in range(a.cycles):
            job, _ = f.submit(huge, *common)
            f.tessera("cancel", job, check_rc=0)
            rows.append(rss(f.coord.pid))
        res["B_16384_raised_limit_cancelled_unmerged"] = {"rss_mib": rows}
        # C: merged in part, then cancelled.
        restart(f)
        scene = scene_of_size(f, a.side)
        f.start_worker("w1", threads=2)
        rows = [rss(f.coord.pid)]
        for _ in range(a.cycles):
            job, _ = f.submit(scene, *common)
            wait_until(lambda: f.job(job)["units_done"] >= a.units, 600, "merges")
            f.tessera("cancel", job, check_rc=0)
            # The merge so far is written (and its buffers freed) by a background thread.
            partial = f.path("state", "results", job + ".partial.exr")
            wait_until(lambda: os.path.exists(partial), 600, "the partial image")
            time.sleep(1)
            rows.append(rss(f.coord.pid))
        res["C_%d_merged_then_cancelled" % a.side] = {"units_merged_per_cycle": a.units,
                                                       "rss_mib": rows}
        f.stop()
    finally:
        farm_harness.kill_all()
    res["loadavg_end"] = open("/proc/loadavg").read().split()[:3]
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
