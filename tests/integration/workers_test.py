#!/usr/bin/env python3
"""The farm's workers as an operator sees them (label `integration`), as separate processes on
loopback: their host facts and versions in `tessera workers`, `--version` of every program,
pools (worker --tags, submit --require, a job's waiting reason) and `worker unblock --json`.

Uses farm_harness.Farm (coordinator and workers with ephemeral ports, all stopped at exit).
Python standard library only. Never asserts on wall-clock durations.
"""
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from farm_harness import check, run_cases, wait_until  # noqa: E402

ARGS = SMALL = None  # set by run_cases


def workers(f):
    return json.loads(f.tessera("workers", "--json", check_rc=0).stdout)["workers"]


def wait_worker(f, name):
    wait_until(lambda: any(w["name"] == name and w["state"] == "idle" for w in workers(f)),
               60, "worker %s registered" % name)
    return next(w for w in workers(f) if w["name"] == name)


def case_version(f):
    for exe in ("tessera", "tessera-worker", "tessera-coordinator"):
        r = subprocess.run([f.exe(exe), "--version"], capture_output=True, text=True, timeout=60)
        check(r.returncode == 0, "%s --version: rc %d %r" % (exe, r.returncode, r.stderr))
        out = r.stdout
        check(out.startswith(exe + " ") and "(commit " in out and "shading: scalar" in out and
              "embree: " in out and "compiled for: " in out, "%s --version: %r" % (exe, out))
    # The worker reports the same full version at registration.
    f.start_worker("w1")
    w = wait_worker(f, "w1")
    first = subprocess.run([f.exe("tessera-worker"), "--version"], capture_output=True,
                           text=True).stdout.splitlines()[0]
    check(first == "tessera-worker " + w["version"], "registered %r, --version %r" %
          (w["version"], first))


def case_host_facts(f):
    f.start_worker("w1", threads=2)
    w = wait_worker(f, "w1")
    check(w["host"] and w["cores"] and w["cores"] >= 1 and w["isa"] in
          ("sse2", "sse4.2", "avx", "avx2", "avx512") and w["memory_bytes"] > 0 and
          w["load"] is not None and "commit" in w["version"], "host facts: %s" % w)
    head, row = f.tessera("workers", check_rc=0).stdout.splitlines()[:2]
    for col in ("HOST", "CORES", "LOAD", "TAGS"):
        check(col in head.split(), "no %s column: %r" % (col, head))
    check(w["host"] in row.split(), "no host in %r" % row)
    long_out = f.tessera("workers", "--long", check_rc=0).stdout
    check("VERSION" in long_out and w["isa"] in long_out, long_out)


def case_tags(f):
    f.start_worker("plain")
    wait_worker(f, "plain")
    job, _ = f.submit(SMALL, "--spp", 2, "--require", "gpu,big")
    j = f.job(job)
    check(j["state"] == "queued" and j["require_tags"] == ["gpu", "big"] and
          "gpu,big" in (j["waiting_reason"] or ""), "tagged job: %s" % j)
    out = f.tessera("status", job, check_rc=0).stdout
    check("requires   workers with tags gpu,big" in out and "waiting    " in out, out)
    f.worker_args, saved = f.worker_args + ["--tags", "big,gpu"], f.worker_args
    f.start_worker("gpu")
    f.worker_args = saved
    f.wait_state(job, ["done"])
    check(f.job(job)["waiting_reason"] is None, "still waiting: %s" % f.job(job))
    rows = {w["name"]: w for w in workers(f)}
    check(rows["gpu"]["tags"] == ["big", "gpu"] and rows["gpu"]["units_done"] > 0 and
          rows["plain"]["units_done"] == 0, "who rendered: %s" % rows)
    f.tessera("submit", SMALL, "--require", "bad tag", check_rc=2)


def case_unblock_json(f):
    f.start_worker("w2")
    w = wait_worker(f, "w2")
    r = json.loads(f.tessera("worker", "unblock", "w2", "--json", check_rc=0).stdout)
    check(r["id"] == w["id"] and r["name"] == "w2" and r["jobs"] == [],
          "unblock --json: %s (worker %s)" % (r, w["id"]))


if __name__ == "__main__":
    sys.exit(run_cases(globals(), name_prefix="workers-"))
