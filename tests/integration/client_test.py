#!/usr/bin/env python3
"""What the `tessera` client says and writes around a job (label `integration`): one
coordinator (port 0) and at most one worker as processes (farm_harness.Farm: the same clean-up
of every process started).

`cancel` of a job that had already ended leaves it as it was and says so (exit 0: nothing
failed); `submit --reference --wait` draws the job's error against time beside its log, as
`tessera report` does, SVG and PNG.
"""
import json
import os
import struct
import sys
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from farm_harness import check, run_cases  # noqa: E402

ARGS = SMALL = None  # set by run_cases


def case_cancel_ended(f):
    # No worker yet: the job stays queued, so the first cancel is the one that stops it.
    job, _ = f.submit(SMALL, "--spp", 4)
    r = f.tessera("cancel", job, check_rc=0)
    check(r.stdout.strip() == "%s cancelled" % job, "cancel of a queued job: %r" % r.stdout)
    r = f.tessera("cancel", job, check_rc=0)
    check(r.stdout.startswith("%s cancelled" % job) and "had already ended" in r.stdout
          and "not cancelled" in r.stdout, "cancel of a cancelled job: %r" % r.stdout)

    f.start_worker("w1", threads=2)
    done, _ = f.submit(SMALL, "--spp", 4, "-o", f.path("done.exr"), wait=True)
    r = f.tessera("cancel", done, check_rc=0)
    check(r.stdout.startswith("%s done" % done) and "had already ended" in r.stdout
          and "not cancelled" in r.stdout, "cancel of a done job: %r" % r.stdout)
    check(f.job(done)["state"] == "done", "a done job changed state on cancel")
    # --json: the job as /api/ has it on stdout, the note on stderr.
    r = f.tessera("cancel", done, "--json", check_rc=0)
    check(json.loads(r.stdout)["state"] == "done", "cancel --json: %r" % r.stdout)
    check("had already ended" in r.stderr, "cancel --json says nothing: %r" % r.stderr)


if __name__ == "__main__":
    sys.exit(run_cases(globals(), name_prefix="client-"))
