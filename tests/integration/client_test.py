#!/usr/bin/env python3
"""What the `tessera` client says and writes around a job (label `integration`): one
coordinator (port 0) and at most one worker as processes (farm_harness.Farm: the same clean-up
of every process started).

`cancel` of a job that had already ended leaves it as it was and says so (exit 0: nothing
failed); errors are worded as a user reads them, never with the name of an RPC, and name the
flag to use; an ended job shows no ETA; `submit --reference --wait` draws the job's error against time beside its log, as
`tessera report` does, SVG and PNG; an error estimate always comes with whether it can be
trusted.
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


RPC_NAMES = ("FetchResult", "RetryJob", "SetJobPriority", "CancelJob", "GetJob", "DeleteJob")


def case_errors_and_eta(f):
    # No worker: the job stays queued.
    job, _ = f.submit(SMALL, "--spp", 4)
    r = f.tessera("fetch", job, "-o", f.path("early.exr"), check_rc=1)
    check(not any(n in r.stderr for n in RPC_NAMES), "an RPC's name: %r" % r.stderr)
    check("--partial" in r.stderr, "fetch of a queued job names no --partial: %r" % r.stderr)
    f.start_worker("w1", threads=2)
    done, _ = f.submit(SMALL, "--spp", 4, "-o", f.path("done.exr"), wait=True)
    # An ended job has no ETA: `-`, as the dashboard shows it.
    line = [l for l in f.tessera("jobs", check_rc=0).stdout.splitlines() if l.startswith(done)]
    # Columns: JOB STATE PRIO AGE NAME OWNER ETA PROGRESS...
    check(line and line[0].split()[6] == "-", "a done job's ETA: %r" % line)
    for args in (("retry", done), ("priority", done, "3")):
        r = f.tessera(*args)
        check(r.returncode != 0, "%s of a done job succeeded" % args[0])
        check(not any(n in r.stderr for n in RPC_NAMES), "an RPC's name: %r" % r.stderr)
        check(done in r.stderr, "%s: the job is not named: %r" % (args[0], r.stderr))


def png_size(path):
    with open(path, "rb") as fh:
        head = fh.read(24)
    check(head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", "%s is no PNG" % path)
    return struct.unpack(">II", head[16:24])


def case_submit_reference_plot(f):
    f.start_worker("w1", threads=2)
    f.tessera("render", SMALL, "--spp", 64, "--seed", 1000003, "--threads", 2, "--no-log",
              "-o", f.path("ref.exr"), check_rc=0, timeout=300)
    _, r = f.submit(SMALL, "--spp", 16, "--pass-spp", 4, "--seed", 7, "--reference",
                    f.path("ref.exr"), "-o", f.path("farm.exr"), wait=True)
    svg, png = f.path("farm.convergence.svg"), f.path("farm.convergence.png")
    check(os.path.exists(svg) and os.path.exists(png),
          "submit --reference --wait drew no plot: %s" % r.stderr)
    check(png in r.stderr, "the done line does not name the plot: %s" % r.stderr)
    root = ET.parse(svg).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    curves = root.findall(".//s:polyline[@class='curve']", ns)
    check(len(curves) == 1 and len(curves[0].get("points").split()) >= 2,
          "one curve expected in %s" % svg)
    check(png_size(png) == (int(root.get("width")), int(root.get("height"))),
          "the PNG's size is not the SVG's")


def log_rows(path):
    """The data rows of a convergence log as dicts of strings."""
    lines = [l for l in open(path).read().splitlines() if l and not l.startswith("#")]
    header = lines[0].split(",")
    return [dict(zip(header, l.split(","))) for l in lines[1:]]


def check_reliable_column(path):
    rows = log_rows(path)
    check(rows and all(r.get("est_reliable") in ("0", "1") for r in rows),
          "est_reliable not 0 or 1 in every row of %s: %s" % (path, rows))
    check(all(r["est_reliable"] == "0" for r in rows if r["est_relmse"] == ""),
          "a row without an estimate said reliable: %s" % rows)
    return rows


def case_estimate_reliability(f):
    """An estimate is never shown without whether it can be trusted: status, --json, the
    submit --wait and render lines, and the logs' est_reliable column."""
    f.start_worker("w1", threads=2)
    # One pass: no estimate, and why.
    one, _ = f.submit(SMALL, "--spp", 2, "--pass-spp", 2, "-o", f.path("one.exr"), wait=True)
    j = json.loads(f.tessera("status", one, "--json", check_rc=0).stdout)
    check(j["error_estimate"] is None and j["estimate_reliable"] is False
          and "too few" in (j["estimate_note"] or ""), "one pass: %s" % j)
    check_reliable_column(f.path("one.convergence.csv"))
    # Two passes: an estimate, not to be trusted yet, saying so in the text too.
    two, _ = f.submit(SMALL, "--spp", 4, "--pass-spp", 2, "-o", f.path("two.exr"), wait=True)
    j = json.loads(f.tessera("status", two, "--json", check_rc=0).stdout)
    check(j["error_estimate"] is not None and j["estimate_reliable"] is False
          and "too few" in (j["estimate_note"] or ""), "two passes: %s" % j)
    text = f.tessera("status", two, check_rc=0).stdout
    check("(not reliable: too few independent passes or samples yet)" in text, "status text: %s" % text)
    rows = check_reliable_column(f.path("two.convergence.csv"))
    check(rows[-1]["est_relmse"] != "" and rows[-1]["est_reliable"] == "0", "rows %s" % rows)
    # Many passes: the text and the JSON agree, whatever the estimator says of this scene.
    many, r = f.submit(SMALL, "--spp", 32, "--pass-spp", 2, "--seed", 5, "-o",
                       f.path("many.exr"), wait=True)
    j = json.loads(f.tessera("status", many, "--json", check_rc=0).stdout)
    text = f.tessera("status", many, check_rc=0).stdout
    check(j["error_estimate"] is not None, "no estimate after 16 passes: %s" % j)
    check(("(reliable)" in text) == j["estimate_reliable"]
          and (j["estimate_note"] is None) == j["estimate_reliable"], "%s\n%s" % (j, text))
    listed = json.loads(f.tessera("jobs", "--json", check_rc=0).stdout)["jobs"]
    check([x["estimate_reliable"] for x in listed if x["id"] == many] == [j["estimate_reliable"]],
          "jobs --json differs from status --json: %s" % listed)
    rows = check_reliable_column(f.path("many.convergence.csv"))
    check(rows[-1]["est_reliable"] == ("1" if j["estimate_reliable"] else "0"),
          "the log's last row %s, the job %s" % (rows[-1], j))
    # A local render says it on its final line and in its log.
    r = f.tessera("render", SMALL, "--spp", 4, "--pass-spp", 2, "--threads", 2, "-o",
                  f.path("local.exr"), check_rc=0)
    check("estimated relMSE" in r.stdout and "(not reliable: too few independent passes or samples yet)"
          in r.stdout, "render's final line: %s" % r.stdout)
    rows = check_reliable_column(f.path("local.convergence.csv"))
    check(rows[-1]["est_reliable"] == "0", "local rows %s" % rows)


if __name__ == "__main__":
    sys.exit(run_cases(globals(), name_prefix="client-"))
