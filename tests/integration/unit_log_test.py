#!/usr/bin/env python3
"""A unit's log with a real worker (label `integration`): what the worker said while rendering
a unit (its host and threads, the scene's fetch and load, the render and encode times) is read back with `tessera units JOB --log UNIT`, as text and as
the JSON of GET /api/jobs/ID/units/U/log.
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from farm_harness import check, run_cases  # noqa: E402

ARGS = SMALL = None  # set by run_cases


def case_units_log(f):
    f.start_worker("w1", threads=1)
    job, _ = f.submit(SMALL, "--spp", 4, "-o", f.path("small.exr"), wait=True)
    r = f.tessera("units", job, "--log", 0, check_rc=0)
    out = r.stdout
    for want in ("attempt 1 on w1: rendered", "render threads", "scene loaded in",
                 "rendered ", "encoded the tile in", "done in"):
        check(want in out, "units --log 0 lacks %r:\n%s" % (want, out))
    r = f.tessera("units", job, "--log", 0, "--json", check_rc=0)
    doc = json.loads(r.stdout)
    check(doc["job_id"] == job and doc["unit"] == 0, "units --log --json: %r" % doc)
    check(len(doc["attempts"]) == 1 and doc["attempts"][0]["worker"] == "w1"
          and not doc["attempts"][0]["failed"] and "encoded the tile" in doc["attempts"][0]["text"],
          "units --log --json: %r" % doc)
    # A unit beyond the job's: an error that names the range.
    r = f.tessera("units", job, "--log", 100000)
    check(r.returncode != 0 and "units 0 to" in r.stderr, "unit out of range: %r" % r.stderr)


if __name__ == "__main__":
    sys.exit(run_cases(globals(), name_prefix="unitlog-"))
