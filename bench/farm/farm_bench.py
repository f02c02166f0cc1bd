#!/usr/bin/env python3
"""Farm overhead and scaling (a benchmark, not a test; Python standard library only).

  1. `tessera render --threads T` against one worker with T threads through a local farm
     (coordinator + worker as separate processes on loopback): farm overhead.
  2. Two single-thread workers against one: scaling.
  3. The worker's peak resident memory (VmHWM) after a job, for --scene and, with --heavy,
     for a heavy scene. (Bytes per tile: bench/embree measures the encoded results.)

Times are the coordinator's render time of the job (first lease to last merge) and, for the
whole path, the wall time of `tessera submit --wait` (hashing, upload, scheduling, fetch).
Each figure is the median of --repeat runs, with min and max; `--json FILE` writes them all.
Usage:
  bench/farm/farm_bench.py --bin build/bin --scene scenes/cbox/cbox.xml --spp 16 \
      [--heavy HEAVY.xml --heavy-spp 4] [--memory-only] [--json out.json]
--memory-only skips 1 and 2 (it needs --heavy). `--bin-b OTHER/bin` measures a second build in
the same run (A/B): in every round its farm job follows the first one's, and both are
compared with the same local renders (with --json, "overhead" and "scaling" become lists).
"""
import argparse
import json
import os
import re
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time


def run(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        sys.exit("farm_bench: %s failed (%d):\n%s%s" % (" ".join(map(str, cmd)), r.returncode,
                                                        r.stdout, r.stderr))
    return r


class Farm:
    def __init__(self, bin_dir, work, workers, threads, worker_args=()):
        self.bin, self.procs = bin_dir, []
        port_file = os.path.join(work, "port")
        self.procs.append(subprocess.Popen(
            [os.path.join(bin_dir, "tessera-coordinator"), "--listen", "127.0.0.1:0",
             "--state", os.path.join(work, "state"), "--port-file", port_file,
             "--log-level", "warn"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(200):
            if os.path.exists(port_file):
                break
            time.sleep(0.05)
        self.addr = "127.0.0.1:" + open(port_file).read().strip()
        for i in range(workers):
            self.procs.append(subprocess.Popen(
                [os.path.join(bin_dir, "tessera-worker"), "--coordinator", self.addr,
                 "--threads", str(threads), "--cache", os.path.join(work, "cache%d" % i),
                 "--log-level", "warn", *worker_args], stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL))
        deadline = time.time() + 20
        while time.time() < deadline:
            w = json.loads(self.tessera("workers", "--json").stdout)["workers"]
            if len(w) == workers:
                break
            time.sleep(0.1)

    def tessera(self, *args):
        return run([os.path.join(self.bin, "tessera"), *args, "--coordinator", self.addr])

    def job(self, scene, spp, out):
        """(job render seconds, wall seconds of submit --wait, CPU seconds of the farm's
        processes plus the client's); self.last holds the job's status and I/O figures."""
        pids = [p.pid for p in self.procs]
        t0, c0, cc0 = time.time(), cpu_of(pids), children_cpu()
        r = self.tessera("submit", scene, "--spp", spp, "--seed", 1, "--wait", "-o", out)
        wall = time.time() - t0
        cpu = cpu_of(pids) - c0 + children_cpu() - cc0
        job = r.stdout.split()[0]
        info = json.loads(self.tessera("status", job, "--json").stdout)
        self.last = {"info": info,
                     "worker_vmhwm_bytes": [vmhwm(p.pid) for p in self.procs[1:]]}
        return info["render_seconds"], wall, cpu

    def stop(self):
        for p in self.procs:
            p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def cpu_of(pids):
    """User + system CPU seconds of running processes (Linux /proc)."""
    tck = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in pids:
        fields = open("/proc/%d/stat" % pid).read().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / tck
    return total


def vmhwm(pid):
    """Peak resident set size of a process in bytes (Linux /proc)."""
    for line in open("/proc/%d/status" % pid):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    return 0


def med(runs):
    """Median, min and max of each field of a list of equal-length tuples."""
    return [{"median": statistics.median(v), "min": min(v), "max": max(v)} for v in zip(*runs)]


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def one_local(args, work, threads, i):
    t0, c0 = time.time(), children_cpu()
    r = run([os.path.join(args.bin, "tessera"), "render", args.scene, "--spp", args.spp,
             "--seed", 1, "--threads", threads, "--no-log", "-o",
             os.path.join(work, "local%d.exr" % i)])
    wall = time.time() - t0
    return float(re.search(r" in ([0-9.]+)s", r.stdout).group(1)), wall, children_cpu() - c0


def compare(args, work, workers, threads, local_threads):
    """Medians (with min and max) of --repeat runs of the farm and of the local render, run
    alternately so that load from elsewhere on the machine hits both alike; with --bin-b, a
    second farm of those programs takes its turn after the first in every round. Returns
    per farm (first --bin, then --bin-b) lists of: farm [render, wall, cpu] medians, runs and
    the last job's record; and the local [render, wall, cpu] medians (or None) and runs."""
    bins = [args.bin] + ([args.bin_b] if args.bin_b else [])
    farms = []
    try:
        for b in bins:
            d = tempfile.mkdtemp(dir=work)
            farms.append((Farm(b, d, workers, threads), d))
            # Uploads, the worker's cache, its first scene load and the unit-time estimate.
            farms[-1][0].job(args.scene, 1, os.path.join(d, "warm.exr"))
        fr, lr = [[] for _ in farms], []
        for i in range(args.repeat):
            if local_threads:
                lr.append(one_local(args, farms[0][1], local_threads, i))
            for k, (f, d) in enumerate(farms):
                fr[k].append(f.job(args.scene, args.spp, os.path.join(d, "farm%d.exr" % i)))
        return ([med(r) for r in fr], fr, [f.last for f, _ in farms], (med(lr) if lr else None),
                lr)
    finally:
        for f, _ in farms:
            f.stop()


def worker_memory(args, work, scene, spp, worker_args=()):
    """Peak RSS of a one-worker farm after one job of `scene`, and the job's I/O figures."""
    d = tempfile.mkdtemp(dir=work)
    f = Farm(args.bin, d, 1, args.threads, worker_args)
    try:
        f.job(scene, spp, os.path.join(d, "mem.exr"))
        info = f.last["info"]
        return {"scene": scene, "spp": spp, "worker_vmhwm_bytes": f.last["worker_vmhwm_bytes"][0],
                "units": info["units_total"],
                "render_seconds": info["render_seconds"]}
    finally:
        f.stop()


def m(x):
    return x["median"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="build/bin")
    ap.add_argument("--scene", default="scenes/cbox/cbox.xml")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--threads", type=int, default=2, help="threads for the overhead test")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--heavy", help="a heavy scene for the worker-memory figure")
    ap.add_argument("--heavy-spp", type=int, default=4)
    ap.add_argument("--memory-only", action="store_true",
                    help="only the worker-memory figure (needs --heavy)")
    ap.add_argument("--json", help="write every figure here")
    ap.add_argument("--bin-b", help="a second build's programs (A/B): its farm runs after the "
                    "first in every round, against the same local renders")
    args = ap.parse_args()
    bins = [args.bin] + ([args.bin_b] if args.bin_b else [])
    labels = [" A", " B"] if args.bin_b else [""]
    if args.memory_only and not args.heavy:
        ap.error("--memory-only needs --heavy")
    work = tempfile.mkdtemp(prefix="tessera-farm-bench-")
    res = {"scene": args.scene, "spp": args.spp, "threads": args.threads,
           "repeat": args.repeat, "load_before": os.getloadavg()}
    try:
        print("load average before: %.1f %.1f %.1f" % os.getloadavg())
        if not args.memory_only:
            ones, fr, lasts, loc, lr = compare(args, work, 1, args.threads, args.threads)
            print("overhead: %s, %d spp, %d threads (median of %d, min-max)" %
                  (args.scene, args.spp, args.threads, args.repeat))
            print("  tessera render          %7.2f s render (%.2f s wall, %.2f s CPU)" % tuple(map(m, loc)))
            res["overhead"] = []
            for k, (one, runs, last) in enumerate(zip(ones, fr, lasts)):
                tag = labels[k]
                ratio = med([(a[0] / b[0], a[1] / b[1], a[2] / b[2]) for a, b in zip(runs, lr)])
                print("  %s%7.2f s render (%.2f s wall of submit --wait, %.2f s CPU of "
                      "coordinator + worker + client)" %
                      ((("farm%s, 1 worker" % tag).ljust(24),) + tuple(map(m, one))))
                print("  %s%7.3f (%.3f-%.3f) render, %.3f wall, %.3f CPU" %
                      (("farm%s / local" % tag).ljust(24), m(ratio[0]), ratio[0]["min"],
                       ratio[0]["max"], m(ratio[1]), m(ratio[2])))
                units = last["info"]["units_total"]
                o = {"bin": bins[k], "local": loc, "farm": one, "farm_over_local": ratio,
                     "units": units, "tile_size": last["info"]["tile_size"],
                     "passes": last["info"]["passes"],
                     "unit_seconds_one_worker": m(one[0]) / max(1, units)}
                res["overhead"].append(o)
                print("  %s%d units (%d tiles x %d passes): %.4f s per unit for one worker" %
                      (tag.strip() + ": " if tag else "", units, last["info"]["tiles"], last["info"]["passes"],
                       o["unit_seconds_one_worker"]))
            s1, f1, _, l1, _ = compare(args, work, 1, 1, 1)
            s2, f2, _, _, _ = compare(args, work, 2, 1, 0)
            print("scaling: single-thread workers")
            print("  tessera render, 1 thread %6.2f s render (%.2f s wall, %.2f s CPU)" % tuple(map(m, l1)))
            res["scaling"] = []
            for k in range(len(bins)):
                speed = med([(a[0] / b[0], a[1] / b[1]) for a, b in zip(f1[k], f2[k])])
                tag = labels[k]
                print("  %s%7.2f s render (%.2f s wall, %.2f s CPU)" %
                      ((("1 worker%s" % tag).ljust(24),) + tuple(map(m, s1[k]))))
                print("  %s%7.2f s render (%.2f s wall, %.2f s CPU)" %
                      ((("2 workers%s" % tag).ljust(24),) + tuple(map(m, s2[k]))))
                print("  %s%7.2fx (%.2f-%.2f) render, %.2fx wall" %
                      (("speed-up%s" % tag).ljust(24), m(speed[0]), speed[0]["min"],
                       speed[0]["max"], m(speed[1])))
                res["scaling"].append({"bin": bins[k], "local_1thread": l1, "one_worker": s1[k],
                                       "two_workers": s2[k], "speedup": speed})
            if len(bins) == 1:  # the shape bench/compare reads
                res["overhead"], res["scaling"] = res["overhead"][0], res["scaling"][0]
        if args.heavy:
            small = worker_memory(args, work, args.scene, 1)
            big = worker_memory(args, work, args.heavy, args.heavy_spp)
            compact = worker_memory(args, work, args.heavy, args.heavy_spp, ["--compact-bvh"])
            res["memory"] = {"small": small, "heavy": big, "heavy_compact": compact}
            print("worker peak RSS: %.1f MiB after a job of %s, %.1f MiB after %s" %
                  (small["worker_vmhwm_bytes"] / 2**20, small["scene"],
                   big["worker_vmhwm_bytes"] / 2**20, big["scene"]))
            print("  difference              %7.1f MiB" %
                  ((big["worker_vmhwm_bytes"] - small["worker_vmhwm_bytes"]) / 2**20))
            print("  with --compact-bvh      %7.1f MiB (difference %.1f MiB)" %
                  (compact["worker_vmhwm_bytes"] / 2**20,
                   (compact["worker_vmhwm_bytes"] - small["worker_vmhwm_bytes"]) / 2**20))
        print("  (machine: %d cores; load average after: %.1f %.1f %.1f; not controlled)" %
              ((os.cpu_count(),) + os.getloadavg()))
        res["load_after"] = os.getloadavg()
        if args.json:
            with open(args.json, "w") as f:
                json.dump(res, f, indent=2)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
