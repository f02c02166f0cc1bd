#!/usr/bin/env python3
"""Pause, resume and extend with real workers (label `integration`): one coordinator (port 0)
and its workers as processes (farm_harness.Farm).

A paused job leases nothing (what was out is merged) and is still paused after the coordinator
restarts; an extended done job ends with the image of a job submitted with the new
spp and the same seed, as `tessera diff` shows (relMSE 0 but for the order of float sums).
"""
import json
import os
import re
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from farm_harness import check, run_cases, wait_until  # noqa: E402

ARGS = SMALL = None  # set by run_cases


def restart_coordinator(f):
    f.coord.send_signal(signal.SIGTERM)
    check(f.coord.wait(timeout=15) == 0, "the coordinator did not stop cleanly")
    f.start_coordinator(f.addr)


def same_as_fresh(f, extended, spp, seed):
    out = f.path("extended.exr")
    f.tessera("fetch", extended, "-o", out, check_rc=0)
    fresh, _ = f.submit(SMALL, "--spp", spp, "--seed", seed, "-o", f.path("fresh.exr"),
                        wait=True)
    r = f.tessera("diff", out, f.path("fresh.exr"), check_rc=0)
    m = re.search(r"relMSE ([0-9.e+-]+)", r.stdout)
    check(m and float(m.group(1)) < 1e-10, "extended and fresh images differ: %r" % r.stdout)


def case_pause_resume_restart(f):
    f.start_worker("w1", threads=1, delay_ms=150)
    job, _ = f.submit(SMALL, "--spp", 8, "--seed", 5)
    f.wait_state(job, ["running"])
    r = f.tessera("pause", job, check_rc=0)
    check(r.stdout.startswith("%s paused" % job), "pause says: %r" % r.stdout)
    # What was out comes back and is merged; nothing more goes out.
    j = wait_until(lambda: (lambda j: j if j["units_leased"] == 0 else None)(f.job(job)), 60,
                   "the paused job's leases to come back")
    done = j["units_done"]
    time.sleep(1)
    j = f.job(job)
    check(j["state"] == "paused" and j["units_done"] == done and j["units_leased"] == 0,
          "a paused job went on: %r" % j)
    restart_coordinator(f)
    check(f.job(job)["state"] == "paused", "not paused after a restart")
    check(any(l.startswith(job) and " paused " in l
              for l in f.tessera("jobs", check_rc=0).stdout.splitlines()),
          "jobs does not list it paused")
    listed = json.loads(f.tessera("jobs", "--state", "paused", "--json", check_rc=0).stdout)
    check([x["id"] for x in listed["jobs"]] == [job], "jobs --state paused: %r" % listed)
    f.tessera("resume", job, check_rc=0)
    f.wait_state(job, ["done"])


def case_extend_done(f):
    f.start_worker("w1", threads=2)
    done, _ = f.submit(SMALL, "--spp", 4, "--seed", 3, wait=True)
    r = f.tessera("extend", done, "--spp", 12, "--json", check_rc=0)
    check('"queued"' in r.stdout or '"running"' in r.stdout, "extend of a done job: %r" % r.stdout)
    f.wait_state(done, ["done"])
    same_as_fresh(f, done, 12, 3)
    # Refused: lower spp (usage, exit 2), a cancelled job (exit 1, naming retry).
    f.tessera("extend", done, "--spp", 6, check_rc=2)
    f.stop_worker("w1")
    job, _ = f.submit(SMALL, "--spp", 4)
    f.tessera("cancel", job, check_rc=0)
    r = f.tessera("extend", job, "--spp", 8, check_rc=1)
    check("retry" in r.stderr, "extend of a cancelled job: %r" % r.stderr)


if __name__ == "__main__":
    sys.exit(run_cases(globals(), "pause_extend."))
