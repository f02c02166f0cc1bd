#!/usr/bin/env python3
"""A farm job's convergence log end to end (label `integration`): one coordinator (port 0) and
one worker as processes, driven by the `tessera` client as the other
drivers (farm_harness.Farm: the same clean-up of every process started).

`submit --reference --wait` writes OUT.convergence.csv beside its image; `tessera report JOB`
fetches the log and reports it with the true error and the estimate, alone and mixed with a
local render's log; `fetch --log` writes the same log; the reference never reaches the worker.
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools",
                                "python"))
import convergence_log  # noqa: E402
from farm_harness import check, run_cases  # noqa: E402

ARGS = SMALL = None  # set by run_cases


def read_log(path):
    log = convergence_log.read(path)
    return log.meta, log.rows


def table_rows(summary):
    """The data rows of the report's markdown table, as lists of cells."""
    out = []
    for line in summary.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("| ") and not line.startswith("| curve") and len(cells) > 5:
            out.append(cells)
    return out


def case_convergence_log(f):
    small = SMALL
    # One render thread renders one unit at a time, in lease order, so the first pass is
    # complete after the first four merges and every later merge adds a row. (A worker of T
    # threads renders T units at once: one late unit of the first pass would hold back every
    # row before it, and the count would depend on timing.)
    f.start_worker("w1", threads=1)
    # A reference of another seed, far less noisy than the job.
    f.tessera("render", small, "--spp", 256, "--seed", 1000003, "--threads", 2, "--no-log",
              "-o", f.path("ref.exr"), check_rc=0, timeout=300)
    # 4 tiles x 4 passes: the log has a row per merged unit, so a 4-pass job has a curve.
    job, r = f.submit(small, "--spp", 16, "--pass-spp", 4, "--seed", 7, "--reference",
                      f.path("ref.exr"), "-o", f.path("farm.exr"), wait=True)
    log = f.path("farm.convergence.csv")
    check(os.path.exists(log), "submit --wait wrote no %s: %s" % (log, r.stderr))
    meta, rows = read_log(log)
    check(meta.get("source") == "farm" and meta.get("image") == "farm.exr"
          and meta.get("reference") == "ref.exr", "log header %s" % meta)
    both = [x for x in rows if x["relmse"] is not None and x["est_relmse"] is not None]
    check(len(rows) >= 8 and len(both) >= 4,
          "%d rows, %d with both errors: %s" % (len(rows), len(both), rows))
    check(all(x["relmse"] is not None for x in rows), "a row without the true error: %s" % rows)
    check(float(rows[-1]["spp"]) == 16 and float(rows[-1]["cpu_seconds"]) > 0,
          "last row %s" % rows[-1])
    secs = [float(x["seconds"]) for x in rows]
    check(secs == sorted(secs), "seconds go back: %s" % secs)
    # The last row's true error is the final image's (as `tessera diff` measures it).
    d = json.loads(f.tessera("diff", f.path("farm.exr"), f.path("ref.exr"), "--json",
                                       check_rc=0).stdout)
    check(abs(float(rows[-1]["relmse"]) / d["relmse"] - 1) < 1e-3,
          "last row's relMSE %s, the image's %g" % (rows[-1]["relmse"], d["relmse"]))

    # `tessera report JOB`: both errors, one curve with every row.
    out = f.path("report")
    r = f.tessera("report", job, "-o", out, "--no-plot", check_rc=0)
    t = table_rows(open(os.path.join(out, "summary.md")).read())
    check(len(t) == 1, "report table %s" % t)
    # curve, scene, error, passes, spp, seconds, final relMSE, ..., final estimated relMSE
    check(t[0][2] == "true" and int(t[0][3]) == len(rows) and float(t[0][6]) > 0
          and float(t[0][11].split()[0]) > 0, "report row %s\n%s" % (t[0], r.stdout))
    merged = read_log(os.path.join(out, "convergence.csv"))[1]
    check(len([x for x in merged if x["relmse"] is not None and x["est_relmse"] is not None]) == len(both),
          "report CSV %s" % merged)

    # A job and a local log in one report, against the reference (the job's image fetched).
    f.tessera("render", small, "--spp", 16, "--pass-spp", 4, "--seed", 7, "--threads", 2,
              "--reference", f.path("ref.exr"), "-o", f.path("local.exr"), check_rc=0)
    out2 = f.path("report2")
    f.tessera("report", job, f.path("local.convergence.csv"), "--reference", f.path("ref.exr"),
              "-o", out2, "--no-plot", check_rc=0)
    t = table_rows(open(os.path.join(out2, "summary.md")).read())
    check(len(t) == 2 and all(c[2] == "true" for c in t), "mixed report %s" % t)
    check(all(c[12] not in ("", "(image not found)") for c in t), "final vs --reference %s" % t)
    # The same seed gives the same image on the farm and here: the same final error.
    check(abs(float(t[0][12]) / float(t[1][12]) - 1) < 1e-4, "final errors %s" % t)

    # fetch --log writes the same rows beside the image it fetches.
    f.tessera("fetch", job, "--log", "-o", f.path("fetched.exr"), check_rc=0)
    fmeta, frows = read_log(f.path("fetched.convergence.csv"))
    check(fmeta.get("image") == "fetched.exr" and frows == rows, "fetched log %s" % fmeta)
    # An unknown job is a clear error.
    r = f.tessera("report", "no-such-job", "-o", f.path("report3"), "--no-plot")
    check(r.returncode != 0 and "no-such-job" in r.stderr, "report of no job: %s" % r.stderr)

    # The worker fetched the scene's blobs, never the reference: the coordinator holds one more.
    coord = set(os.listdir(f.path("state", "blobs")))
    worker = set(os.listdir(f.path("cache-w1", "blobs")))
    check(worker < coord and len(coord - worker) == 1,
          "coordinator blobs %s, worker's %s" % (sorted(coord), sorted(worker)))


if __name__ == "__main__":
    sys.exit(run_cases(globals(), name_prefix="log-"))
