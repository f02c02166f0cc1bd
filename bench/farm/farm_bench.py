#!/usr/bin/env python3
"""Farm overhead and scaling (a benchmark, not a test; Python standard library only).

  1. `tessera render --threads T` against one worker with T threads through a local farm
     (coordinator + worker as separate processes on loopback): farm overhead.
  2. Two single-thread workers against one: scaling.

Times are the coordinator's render time of the job (first lease to last merge) and, for the
whole path, the wall time of `tessera submit --wait` (hashing, upload, scheduling, fetch).
Each figure is the best of --repeat runs. Usage:
  bench/farm/farm_bench.py --bin build/bin --scene scenes/cbox/cbox.xml --spp 16
"""
import argparse
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time


def run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=True, **kw)


class Farm:
    def __init__(self, bin_dir, work, workers, threads):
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
                 "--log-level", "warn"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.time() + 20
        while time.time() < deadline:
            w = json.loads(self.tessera("workers", "--json").stdout)
            if len(w) == workers:
                break
            time.sleep(0.1)

    def tessera(self, *args):
        return run([os.path.join(self.bin, "tessera"), *args, "--coordinator", self.addr])

    def job(self, scene, spp, out):
        """(job render seconds, wall seconds of submit --wait, CPU seconds of the farm's
        processes plus the client's)."""
        pids = [p.pid for p in self.procs]
        t0, c0, cc0 = time.time(), cpu_of(pids), children_cpu()
        r = self.tessera("submit", scene, "--spp", spp, "--seed", 1, "--wait", "-o", out)
        wall = time.time() - t0
        cpu = cpu_of(pids) - c0 + children_cpu() - cc0
        job = r.stdout.split()[0]
        info = json.loads(self.tessera("status", job, "--json").stdout)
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
    """Best of --repeat of the farm and of the local render, run alternately so that load
    from elsewhere on the machine hits both alike."""
    d = tempfile.mkdtemp(dir=work)
    f = Farm(args.bin, d, workers, threads)
    try:
        f.job(args.scene, 1, os.path.join(d, "warm.exr"))  # uploads, worker cache, first load
        best_f = best_l = None
        for i in range(args.repeat):
            l = one_local(args, d, local_threads, i) if local_threads else None
            r = f.job(args.scene, args.spp, os.path.join(d, "farm%d.exr" % i))
            best_f = r if best_f is None or r[0] < best_f[0] else best_f
            if l:
                best_l = l if best_l is None or l[0] < best_l[0] else best_l
        return best_f, best_l
    finally:
        f.stop()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="build/bin")
    ap.add_argument("--scene", default="scenes/cbox/cbox.xml")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--threads", type=int, default=2, help="threads for the overhead test")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="tessera-farm-bench-")
    try:
        print("load average before: %.1f %.1f %.1f" % os.getloadavg())
        one, loc = compare(args, work, 1, args.threads, args.threads)
        print("overhead: %s, %d spp, %d threads" % (args.scene, args.spp, args.threads))
        print("  tessera render          %7.2f s render (%.2f s wall, %.2f s CPU)" % loc)
        print("  farm, 1 worker          %7.2f s render (%.2f s wall of submit --wait, "
              "%.2f s CPU of coordinator + worker + client)" % one)
        print("  farm / local            %7.3f (render), %.3f (wall), %.3f (CPU)" %
              (one[0] / loc[0], one[1] / loc[1], one[2] / loc[2]))
        s1, l1 = compare(args, work, 1, 1, 1)
        s2, _ = compare(args, work, 2, 1, 0)
        print("scaling: single-thread workers")
        print("  tessera render, 1 thread %6.2f s render (%.2f s wall, %.2f s CPU)" % l1)
        print("  1 worker                %7.2f s render (%.2f s wall, %.2f s CPU)" % s1)
        print("  2 workers               %7.2f s render (%.2f s wall, %.2f s CPU)" % s2)
        print("  speed-up                %7.2fx (render), %.2fx (wall)" %
              (s1[0] / s2[0], s1[1] / s2[1]))
        print("  (machine: %d cores; load average after: %.1f %.1f %.1f; not controlled)" %
              ((os.cpu_count(),) + os.getloadavg()))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
