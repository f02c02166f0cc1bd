#!/usr/bin/env python3
"""The worker's Prometheus endpoint (`tessera-worker --metrics-listen`), label `integration`.

Starts a coordinator and one worker (with the metrics endpoint on an ephemeral port, read
from the worker's log) on 127.0.0.1, renders two small jobs of the same scene and scrapes
/metrics before, during and after them:
  - the exposition parses as Prometheus text (every sample has a TYPE, counters end in _total);
  - mid-job, units_done is strictly between 0 and the job's unit count (the values are live);
  - after the first job, units_done equals the job's units, samples equals width*height*spp,
    the scene files were fetched (cache misses) and the scene loaded once, render seconds > 0;
  - after the second job, the scene files came from the cache (hits moved, misses did not);
  - the environment variable TESSERA_METRICS_LISTEN works like the flag, and a malformed
    address is a clear error.
Stops every process it started. Python standard library only.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
import urllib.request
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
from procs import PROCS, Failure, check, kill_all, wait_until  # noqa: E402,F401


SAMPLE = re.compile(r'^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})? (\S+)$')


def parse_exposition(text):
    """Returns {name: value} (labels dropped); fails on anything not Prometheus text."""
    types, values = {}, {}
    for line in text.splitlines():
        if line.startswith("# TYPE "):
            _, _, name, kind = line.split(" ", 3)
            check(kind in ("counter", "gauge"), "unexpected metric type: " + line)
            check(not (kind == "counter") or name.endswith("_total"),
                  "counter %s does not end in _total" % name)
            types[name] = kind
        elif line.startswith("# HELP ") or not line:
            continue
        else:
            m = SAMPLE.match(line)
            check(m, "not a Prometheus sample line: %r" % line)
            check(m.group(1) in types, "sample %s has no TYPE line before it" % m.group(1))
            values[m.group(1)] = float(m.group(3))
    return values


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--scene", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()
    shutil.rmtree(args.work, ignore_errors=True)
    os.makedirs(args.work)
    exe = lambda n: os.path.join(args.bin, n)
    cam = ET.parse(args.scene).getroot().find("camera")
    width = int(cam.find("integer[@name='width']").get("value"))
    height = int(cam.find("integer[@name='height']").get("value"))

    def spawn(cmd, log, env=None):
        p = subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT, cwd=args.work,
                             env=env)
        PROCS.append(p)
        return p

    port_file = os.path.join(args.work, "port")
    coord = spawn([exe("tessera-coordinator"), "--listen", "127.0.0.1:0", "--state",
                   os.path.join(args.work, "state"), "--port-file", port_file],
                  os.path.join(args.work, "coordinator.log"))
    wait_until(lambda: os.path.exists(port_file) or coord.poll() is not None, 20, "coordinator")
    check(coord.poll() is None, "the coordinator exited at start")
    addr = "127.0.0.1:" + open(port_file).read().strip()

    # The address through the environment, as the container images are configured.
    worker_log = os.path.join(args.work, "worker.log")
    env = dict(os.environ, TESSERA_METRICS_LISTEN="127.0.0.1:0")
    # A delay per unit keeps the job running long enough to be caught mid-way.
    worker = spawn([exe("tessera-worker"), "--coordinator", addr, "--threads", "1", "--cache",
                    os.path.join(args.work, "cache"), "--name", "m1", "--poll-ms", "500",
                    "--debug-unit-delay-ms", "60"], worker_log, env=env)

    def metrics_addr():
        m = re.search(r"event=metrics-listening addr=(\S+)", open(worker_log).read())
        check(worker.poll() is None, "the worker exited: " + open(worker_log).read())
        return m.group(1) if m else None

    url = "http://%s/metrics" % wait_until(metrics_addr, 20, "the worker's metrics address")

    def scrape():
        with urllib.request.urlopen(url, timeout=10) as r:
            check(r.status == 200, "GET /metrics returned %d" % r.status)
            check(r.headers.get("Content-Type", "").startswith("text/plain"),
                  "content type %s" % r.headers.get("Content-Type"))
            return parse_exposition(r.read().decode())

    m0 = wait_until(lambda: (lambda m: m if m["tessera_worker_registered"] == 1 else None)(scrape()),
                    20, "the worker to register")
    for name in ("units_done_total", "units_failed_total", "samples_total",
                 "blob_cache_misses_total", "scene_loads_total"):
        check(m0["tessera_worker_" + name] == 0, "%s is %s before any job" % (name, m0))
    check(m0["tessera_worker_threads"] == 1, "threads gauge %s" % m0["tessera_worker_threads"])

    def tessera(*a):
        r = subprocess.run([exe("tessera")] + [str(x) for x in a] + ["--coordinator", addr],
                           capture_output=True, text=True, timeout=120, cwd=args.work)
        check(r.returncode == 0, "tessera %s: %s%s" % (" ".join(map(str, a)), r.stdout, r.stderr))
        return r.stdout

    spp = 8
    job = tessera("submit", args.scene, "--spp", spp, "--pass-spp", 1, "--seed", 1).splitlines()[0]
    mid = None
    while True:
        rec = json.loads(tessera("status", job, "--json"))
        m = scrape()
        if 0 < m["tessera_worker_units_done_total"] < rec["units_total"] and mid is None:
            mid = m
        if rec["state"] in ("done", "failed", "cancelled"):
            break
        time.sleep(0.05)
    check(rec["state"] == "done", "job 1 ended %s" % rec)
    check(mid is not None, "no scrape saw the job part-way (units_done never strictly between 0"
          " and %d)" % rec["units_total"])
    m1 = scrape()
    total = rec["units_total"]
    check(m1["tessera_worker_units_done_total"] == total,
          "units_done %s, the job had %d units" % (m1["tessera_worker_units_done_total"], total))
    check(m1["tessera_worker_samples_total"] == width * height * spp,
          "samples %s, expected %dx%dx%d" % (m1["tessera_worker_samples_total"], width, height, spp))
    check(m1["tessera_worker_units_failed_total"] == 0, "failed units %s" % m1)
    check(m1["tessera_worker_invalid_samples_total"] == 0, "invalid samples in a clean scene")
    check(m1["tessera_worker_blob_cache_misses_total"] >= 1, "no scene file was fetched")
    check(m1["tessera_worker_blob_fetched_bytes_total"] > 0, "no bytes fetched")
    check(m1["tessera_worker_blob_cache_bytes"] > 0, "empty blob cache after a job")
    check(m1["tessera_worker_scene_loads_total"] == 1, "scene loads %s" % m1)
    check(m1["tessera_worker_scene_reuses_total"] == total - 1, "scene reuses %s" % m1)
    check(m1["tessera_worker_render_seconds_total"] > 0, "render seconds did not move")
    check(m1["tessera_worker_busy_threads"] == 0, "busy threads after the job")

    job2 = tessera("submit", args.scene, "--spp", 2, "--seed", 2, "--wait",
                   "-o", os.path.join(args.work, "two.exr")).splitlines()[0]
    m2 = scrape()
    check(m2["tessera_worker_blob_cache_hits_total"] > m1["tessera_worker_blob_cache_hits_total"],
          "the second job's scene files were not cache hits")
    check(m2["tessera_worker_blob_cache_misses_total"] == m1["tessera_worker_blob_cache_misses_total"],
          "the second job fetched scene files again")
    check(m2["tessera_worker_scene_loads_total"] == 2, "scene loads after job %s: %s" % (job2, m2))
    check(m2["tessera_worker_samples_total"] == width * height * (spp + 2), "samples after job 2")

    # A malformed address stops the worker with a message, not a crash.
    r = subprocess.run([exe("tessera-worker"), "--coordinator", addr, "--metrics-listen",
                        "no-port", "--cache", os.path.join(args.work, "cache2")],
                       capture_output=True, text=True, timeout=30)
    check(r.returncode != 0 and "--metrics-listen 'no-port'" in r.stdout + r.stderr,
          "a bad --metrics-listen gave rc %d: %s%s" % (r.returncode, r.stdout, r.stderr))

    for p in (worker, coord):
        p.terminate()
        check(p.wait(timeout=15) == 0, "a process exited %s after SIGTERM" % p.returncode)
    print("worker metrics ok: %d units, %d samples" % (total, m2["tessera_worker_samples_total"]))


if __name__ == "__main__":
    try:
        main()
    except Failure as e:
        print("FAIL:", e)
        for log in ("coordinator.log", "worker.log"):
            path = os.path.join(sys.argv[sys.argv.index("--work") + 1], log)
            if os.path.exists(path):
                print("---- %s (last 30 lines)" % log)
                print("\n".join(open(path).read().splitlines()[-30:]))
        sys.exit(1)
