#!/usr/bin/env python3
"""Retention of ended jobs (label `integration`), as separate processes on loopback: a
coordinator with --retain-jobs forgets the jobs that ended earliest, with their result files,
and `tessera status` / `fetch` of one then fail with "no job" and exit 4; a restart applies a
lower limit to what it recovers, and --retain-seconds removes every ended job and the blobs
no job names any more.

Uses farm_harness.Farm. Python standard library only. Never asserts on wall-clock durations.
"""
import os
import signal
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from farm_harness import check, run_cases, wait_until  # noqa: E402

ARGS = SMALL = None  # set by run_cases


def restart(f, *args):
    f.coord.send_signal(signal.SIGTERM)
    check(f.coord.wait(timeout=15) == 0, "the coordinator's exit code")
    f.coord_args = list(args)
    f.start_coordinator("127.0.0.1:0")


def case_ended_jobs_beyond_retention(f):
    f.coord_args = ["--retain-jobs", "2"]
    f.start_coordinator("127.0.0.1:0")
    f.start_worker("w1", threads=2)
    jobs = [f.submit(SMALL, "--spp", 2, "--name", "j%d" % i, wait=True)[0] for i in range(3)]
    results = f.path("state", "results")
    blobs = f.path("state", "blobs")
    # Retention runs every half second: the earliest job goes, with its files.
    wait_until(lambda: f.tessera("status", jobs[0]).returncode == 4, 30,
               "job %s to be removed" % jobs[0])
    r = f.tessera("status", jobs[0])
    check(r.returncode == 4 and "no job" in r.stderr and "--retain-jobs" in r.stderr,
          "status of a removed job: rc %d %s" % (r.returncode, r.stderr))
    r = f.tessera("fetch", jobs[0], "-o", f.path("gone.exr"))
    check(r.returncode == 4 and "no job" in r.stderr,
          "fetch of a removed job: rc %d %s" % (r.returncode, r.stderr))
    check(not any(n.startswith(jobs[0] + ".") for n in os.listdir(results)),
          "files of the removed job are left: %s" % os.listdir(results))
    for j in jobs[1:]:
        check(f.job(j)["state"] == "done", "job %s was not kept" % j)
    f.tessera("fetch", jobs[2], "-o", f.path("kept.exr"), check_rc=0)
    check(os.listdir(blobs), "the kept jobs' scene blobs are gone")
    # A restart with a lower limit applies it to what it recovers.
    f.stop_worker("w1")
    restart(f, "--retain-jobs", "1")
    f.tessera("status", jobs[1], check_rc=4)
    check(f.job(jobs[2])["state"] == "done", "the last job was not kept")
    f.tessera("fetch", jobs[2], "-o", f.path("kept2.exr"), check_rc=0)
    # An age limit shorter than the jobs' age removes them all, and the blobs with them.
    restart(f, "--retain-seconds", "0.001")
    f.tessera("status", jobs[2], check_rc=4)
    check(not os.listdir(results), "result files are left: %s" % os.listdir(results))
    check(not os.listdir(blobs), "blobs no job names are left: %s" % os.listdir(blobs))


if __name__ == "__main__":
    sys.exit(run_cases(globals(), name_prefix="retention.",
                       no_start=("ended_jobs_beyond_retention",)))
