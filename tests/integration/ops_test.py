#!/usr/bin/env python3
"""Day-to-day operation of a farm (label `integration`), as separate processes on loopback:
one coordinator per port and per state folder, workers that deregister on SIGTERM, the CLI's
exit codes and JSON (one schema with the dashboard's /api/), watch's rate and ETA (also a
target-error job's), Ctrl-C of `submit --wait` and of a local render, job control (priority,
retry, delete, jobs --state --limit), --resolution, argument checks, the coordinator's --help,
and the EXR header.

Uses farm_harness.Farm (coordinator and workers with ephemeral ports, all stopped at exit).
Python standard library only. Never asserts on wall-clock durations.
"""
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from farm_harness import (PROCS, check, local_render, run_cases, same_image,  # noqa: E402
                          wait_until)

ARGS = SMALL = None  # set by run_cases


# ---- helpers -----------------------------------------------------------------------------

def exr_header(path):
    """The attributes of an EXR file's header: {name: (type, value)} (OpenEXR file layout:
    magic, version, then name\\0 type\\0 size value, until an empty name)."""
    data = open(path, "rb").read()
    check(data[:4] == b"\x76\x2f\x31\x01", "%s is not an EXR file" % path)
    pos, out = 8, {}
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        tend = data.index(b"\0", end + 1)
        typ = data[end + 1:tend].decode()
        size = struct.unpack("<i", data[tend + 1:tend + 5])[0]
        raw = data[tend + 5:tend + 5 + size]
        pos = tend + 5 + size
        if typ == "string":
            val = raw.decode()
        elif typ == "int":
            val = struct.unpack("<i", raw)[0]
        elif typ == "float":
            val = struct.unpack("<f", raw)[0]
        elif typ == "double":
            val = struct.unpack("<d", raw)[0]
        elif typ == "m44f":
            val = list(struct.unpack("<16f", raw))
        else:
            val = raw
        out[name] = (typ, val)
    return out


def run_tessera(f, *args, timeout=120):
    """`tessera ARGS` without --coordinator (for commands that must not get one)."""
    return subprocess.run([f.exe("tessera")] + [str(a) for a in args], capture_output=True,
                          text=True, timeout=timeout, cwd=f.dir)


def http_port(f):
    m = wait_until(lambda: re.search(r"event=http-listening address=\S+ port=(\d+)",
                                     open(f.coord_log).read()), 20, "the HTTP port")
    return int(m.group(1))


def get(url):
    with urllib.request.urlopen(url, timeout=30) as r:
        return json.loads(r.read())


def no_sentinels(obj, where):
    """-1 and 0.0 stand for "unknown" nowhere: unknown is null."""
    for k, v in obj.items():
        check(not (isinstance(v, (int, float)) and not isinstance(v, bool) and v < 0),
              "%s: %s is %s (unknown must be null)" % (where, k, v))


# ---- cases -------------------------------------------------------------------------------

def case_two_coordinators(f):
    # The same port: the second coordinator fails with one line that says why.
    port = f.addr.split(":")[1]
    other = f.path("other-state")
    r = subprocess.run([f.exe("tessera-coordinator"), "--listen", "127.0.0.1:" + port,
                        "--state", other], capture_output=True, text=True, timeout=30)
    out = (r.stdout + r.stderr).strip().splitlines()
    check(r.returncode != 0, "a second coordinator started on port %s" % port)
    errors = [l for l in out if " error " in l or "error:" in l.lower() or l.startswith("E")]
    check(len(errors) == 1 and "cannot listen on 127.0.0.1:%s" % port in errors[0] and
          "in use" in errors[0], "second coordinator on the same port said: %s" % out)
    # The same state folder: refused, naming the owner (its pid and address).
    r = subprocess.run([f.exe("tessera-coordinator"), "--listen", "127.0.0.1:0",
                        "--state", f.path("state")], capture_output=True, text=True, timeout=30)
    text = r.stdout + r.stderr
    check(r.returncode != 0, "a second coordinator started on the same --state")
    check("is in use by tessera-coordinator pid %d" % f.coord.pid in text and
          ("port %s" % port) in text, "second coordinator on the same state said: %s" % text)
    check(len([l for l in text.splitlines() if l.strip()]) == 1, "more than one line: %s" % text)
    # The first one still serves, and is the only one.
    f.tessera("jobs", check_rc=0)


def case_worker_deregisters(f):
    f.start_worker("w1", threads=1)
    wait_until(lambda: f.workers_info().get("w1", {}).get("state") == "idle", 30,
               "the worker to register")
    # The table's columns line up under their headings, however long the worker's id.
    head, row = f.tessera("workers", check_rc=0).stdout.splitlines()[:2]
    check(row.find(" idle ") + 1 == head.find("STATE") and row.find(" w1 ") + 1 == head.find("NAME"),
          "workers table misaligned:\n%s\n%s" % (head, row))
    f.stop_worker("w1")  # SIGTERM; waits for exit 0
    w = f.workers_info()["w1"]
    check(w["state"] == "stopped" and w["leases"] == 0, "after SIGTERM: %s" % w)
    check("event=deregistered" in open(f.coord_log).read(), "no deregistration logged")


def case_exit_codes(f):
    bad = f.path("bad.xml")
    open(bad, "w").write(open(SMALL).read().replace('name="fov"', 'name="fvo"'))
    r = run_tessera(f, "render", bad, "-o", f.path("x.exr"))
    check(r.returncode == 2 and "bad.xml:" in r.stderr, "bad scene: rc %d %s" % (r.returncode, r.stderr))
    r = f.tessera("status", "no-such-job")
    check(r.returncode == 4 and "no-such-job" in r.stderr, "unknown job: rc %d %s" % (r.returncode, r.stderr))
    for cmd in (("watch", "no-such-job"), ("fetch", "no-such-job"), ("cancel", "no-such-job"),
                ("retry", "no-such-job"), ("delete", "no-such-job"), ("units", "no-such-job"),
                ("priority", "no-such-job", 3), ("worker", "drain", "nobody")):
        r = f.tessera(*cmd)
        check(r.returncode == 4, "`tessera %s`: rc %d (expected 4) %s" % (" ".join(map(str, cmd)),
                                                                          r.returncode, r.stderr))
    r = run_tessera(f, "rendr", SMALL)
    check(r.returncode == 2 and "unknown command 'rendr'" in r.stderr and
          "did you mean 'render'" in r.stderr, "misspelt command: rc %d %s" % (r.returncode, r.stderr))
    for args, what in ((("render", SMALL, "--spp", 0), "--spp"),
                       (("render", SMALL, "--resolution", "0x10"), "--resolution"),
                       (("submit", SMALL, "--spp", 0), "--spp"),
                       (("render", SMALL, "--max-spp", 8), "--max-spp")):
        r = run_tessera(f, *args)
        check(r.returncode == 2 and what in r.stderr and len(r.stderr.strip().splitlines()) == 1,
              "`%s`: rc %d %r" % (" ".join(map(str, args)), r.returncode, r.stderr))
    r = run_tessera(f, "jobs", "--coordinator", "127.0.0.1:1")
    check(r.returncode == 3, "unreachable: rc %d" % r.returncode)
    # A failed job: 1.
    d = f.path("failing")
    os.makedirs(d)
    shutil.copytree(os.path.join(os.path.dirname(SMALL), "meshes"), os.path.join(d, "meshes"))
    open(os.path.join(d, "f.xml"), "w").write(open(SMALL).read().replace('"diffuse"', '"nope"', 1))
    f.start_worker("w1")
    r = f.tessera("submit", os.path.join(d, "f.xml"), "--no-validate", "--spp", 2, "--wait")
    check(r.returncode == 1, "failed job: rc %d" % r.returncode)


def case_json_schema(f):
    f.coord_args = ["--http-listen", "127.0.0.1:0"]
    f.coord.send_signal(signal.SIGTERM)
    f.coord.wait(timeout=15)
    f.start_coordinator(f.addr)
    api = "http://127.0.0.1:%d" % http_port(f)
    # submit --json: the job record, with its id.
    r = f.tessera("submit", SMALL, "--spp", 16, "--pass-spp", 1, "--json", check_rc=0)
    queued = json.loads(r.stdout)
    job = queued["id"]
    check(queued["state"] == "queued" and queued["started_unix"] is None and
          queued["finished_unix"] is None and queued["eta_seconds"] is None and
          queued["error_estimate"] is None and queued["error"] is None,
          "a queued job's unknowns are not null: %s" % queued)
    no_sentinels(queued, "queued job")
    f.start_worker("w1", threads=1, delay_ms=150)
    wait_until(lambda: f.job(job)["passes_done"] >= 3, 60, "three passes")
    cli = f.job(job)
    http = get(api + "/api/jobs/" + job)
    check(set(cli) == set(http), "CLI and API keys differ: %s" %
          sorted(set(cli) ^ set(http)))
    for k in ("id", "name", "state", "priority", "width", "height", "spp", "seed", "tiles",
              "passes", "units_total", "target_error", "submitted_unix", "started_unix"):
        check(cli[k] == http[k], "%s: CLI %r, API %r" % (k, cli[k], http[k]))
    check(cli["state"] == "running" and cli["finished_unix"] is None and
          cli["error_estimate"] is not None and cli["eta_seconds"] is not None,
          "running job: %s" % cli)
    no_sentinels(cli, "running job")
    listed = json.loads(f.tessera("jobs", "--json", check_rc=0).stdout)
    check(set(listed) == {"jobs"} and set(listed["jobs"][0]) == set(http),
          "jobs --json is not GET /api/jobs's shape: %s" % listed)
    workers = json.loads(f.tessera("workers", "--json", check_rc=0).stdout)
    api_workers = get(api + "/api/workers")
    check(set(workers["workers"][0]) == set(api_workers["workers"][0]),
          "workers --json and /api/workers differ: %s %s" % (workers, api_workers))
    w = workers["workers"][0]
    check(w["jobs"] == [job] or w["state"] == "idle", "the worker does not say what it renders: %s" % w)
    units = json.loads(f.tessera("units", job, "--json", "--limit", 3, check_rc=0).stdout)
    api_units = get(api + "/api/jobs/%s/units?limit=3" % job)
    check(units["total"] == api_units["total"] == cli["units_total"] and
          [u["unit"] for u in units["units"]] == [0, 1, 2] and
          set(units["units"][0]) == set(api_units["units"][0]), "units: %s / %s" % (units, api_units))
    # watch --json: null where unknown, never -1.
    evs = [json.loads(l) for l in f.tessera("watch", job, "--json", check_rc=0).stdout.splitlines()]
    first = evs[0]
    check(first["kind"] == "state" and first["pass"] is None and first["error_estimate"] is None,
          "first event %s" % first)
    check(all(e["error_estimate"] is None or e["error_estimate"] >= 0 for e in evs), "sentinels in events")
    # submit --json --wait: the finished job.
    r = f.tessera("submit", SMALL, "--spp", 2, "--json", "--wait", "-o", f.path("w.exr"), check_rc=0)
    fin = json.loads(r.stdout)
    check(fin["state"] == "done" and fin["progress"] == 1 and fin["eta_seconds"] == 0 and
          fin["finished_unix"] is not None, "submit --json --wait: %s" % fin)
    # ... and the files it wrote, as fetch --json names them.
    check(fin.get("output") == f.path("w.exr"), "submit --json --wait names no output: %r" % r.stdout)
    for k in ("output", "png", "log"):
        check(fin.get(k) and os.path.exists(os.path.join(f.dir, fin[k])),
              "submit --json --wait: %s %r was not written" % (k, fin.get(k)))


def case_watch_eta(f):
    # A known job: 4 tiles x 16 passes at >= 150 ms a unit on one worker. watch started
    # mid-job must measure from the job's start (the coordinator's clock), not its own.
    f.start_worker("w1", threads=1, delay_ms=150)
    job, _ = f.submit(SMALL, "--spp", 16, "--pass-spp", 1)
    wait_until(lambda: f.job(job)["units_done"] >= 20, 90, "20 units")
    p = subprocess.Popen([f.exe("tessera"), "watch", job, "--json", "--coordinator", f.addr],
                         stdout=subprocess.PIPE, text=True)
    PROCS.append(p)
    evs = [json.loads(l) for l in p.stdout]
    p.wait(timeout=120)
    rec = f.job(job)
    started = rec["started_unix"]
    units = [e for e in evs if e["kind"] == "unit" and e["units_done"] < e["units_total"]]
    check(len(units) >= 5, "too few unit events: %d" % len(units))
    for e in units:
        elapsed = e["time_unix"] - started
        rate = e["units_done"] / elapsed
        eta = (e["units_total"] - e["units_done"]) / rate
        check(abs(e["units_per_second"] - rate) <= 1e-6 * rate and
              abs(e["eta_seconds"] - eta) <= 1e-6 * max(eta, 1e-3),
              "event %s: rate %s ETA %s, from the job's start: %s %s" %
              (e["sequence"], e["units_per_second"], e["eta_seconds"], rate, eta))
    # The ETA of the first event seen mid-job points at about when the job ended (the
    # worker's pace is steady): checked against the job's own record, not a stopwatch.
    e = units[0]
    predicted_end = e["time_unix"] + e["eta_seconds"]
    actual_end = rec["finished_unix"]
    span = actual_end - started
    check(abs(predicted_end - actual_end) < 0.5 * span,
          "ETA of the first event seen mid-job predicted an end at +%.2f s, the job ended at "
          "+%.2f s" % (predicted_end - started, span))
    last = evs[-1]
    check(last["state"] == "done" and last["eta_seconds"] == 0 and
          abs(last["units_per_second"] - rec["units_total"] / rec["render_seconds"]) < 1e-6 *
          last["units_per_second"], "final event %s against %s" % (last, rec))
    # On a finished job the text view gives the job's own rate.
    r = f.tessera("watch", job, check_rc=0)
    m = re.findall(r"([\d.]+) units/s", r.stderr)
    # (printed to one decimal)
    check(m and abs(float(m[-1]) - rec["units_total"] / rec["render_seconds"]) <= 0.05 + 1e-9,
          "watch of a finished job: %r against %.3f units/s" %
          (r.stderr, rec["units_total"] / rec["render_seconds"]))


def case_adaptive_eta(f):
    # A target-error job's ETA follows its error (relMSE ∝ 1/t), not its unit cap: once the
    # estimate has settled (after the first quarter of the job), each ETA points at about
    # when the job ended. Checked against the job's own record, not a stopwatch.
    f.start_worker("w1", threads=1, delay_ms=100)
    job, _ = f.submit(SMALL, "--target-error", "6e-4", "--max-spp", 1024, "--pass-spp", 2)
    p = subprocess.Popen([f.exe("tessera"), "watch", job, "--json", "--coordinator", f.addr],
                         stdout=subprocess.PIPE, text=True)
    PROCS.append(p)
    evs = [json.loads(l) for l in p.stdout]
    p.wait(timeout=120)
    rec = f.job(job)
    check(rec["state"] == "done" and rec["units_done"] < rec["units_total"],
          "the job did not end by its error: %s" % rec)
    started, ended = rec["started_unix"], rec["finished_unix"]
    span = ended - started
    late = [e for e in evs if e["kind"] == "unit" and e["state"] == "running" and
            e["eta_seconds"] is not None and e["time_unix"] - started >= 0.25 * span]
    check(len(late) >= 5, "too few events with an ETA: %d of %d" % (len(late), len(evs)))
    # The cap alone would predict the end of all units_total units.
    for e in late:
        predicted = e["time_unix"] + e["eta_seconds"] - started
        check(abs(predicted - span) < 0.5 * span,
              "event %d at +%.2f s predicted the end at +%.2f s; the job ended at +%.2f s "
              "(error %s, target %s)" % (e["sequence"], e["time_unix"] - started, predicted, span,
                                          e["error_estimate"], rec["target_error"]))
    worst = max((abs(e["time_unix"] + e["eta_seconds"] - started - span) for e in late))
    print("target-error ETA: worst predicted end %.0f%% of the job's %d units' span off, over %d "
          "events (cap: %d units)" % (100 * worst / span, rec["units_done"], len(late),
                                      rec["units_total"]))
    check(all(0 <= e["progress"] <= 1 for e in evs) and evs[-1]["progress"] == 1,
          "progress of a target-error job: %s" % [e["progress"] for e in evs[-3:]])
    # Done by its error, well short of its unit cap: whole, in the text views too.
    progress = [l for l in f.tessera("status", job, check_rc=0).stdout.splitlines()
                if l.startswith("progress")]
    check(progress and re.match(r"progress\s+100% ", progress[0]) and
          "(at most %d)" % rec["units_total"] in progress[0], "status says %s" % progress)
    row = [l for l in f.tessera("jobs", check_rc=0).stdout.splitlines() if l.startswith(job)]
    check(row and " 100% " in row[0], "jobs says %s" % row)


def case_interrupt(f):
    # Ctrl-C of submit --wait: 130, and it says the job goes on and how to follow it.
    f.start_worker("w1", threads=1, delay_ms=200)
    p = subprocess.Popen([f.exe("tessera"), "submit", SMALL, "--spp", "16", "--pass-spp", "1",
                          "--wait", "--coordinator", f.addr], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=f.dir)
    PROCS.append(p)
    job = p.stdout.readline().strip()
    wait_until(lambda: f.job(job)["units_done"] >= 2, 60, "two units")
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=30)[1]
    check(p.returncode == 130, "submit --wait after Ctrl-C: rc %d" % p.returncode)
    check("tessera watch %s" % job in err and "tessera fetch %s" % job in err and
          "goes on" in err, "Ctrl-C message: %r" % err)
    check(f.job(job)["state"] == "running", "the job did not keep running")
    f.tessera("cancel", job, check_rc=0)
    # Ctrl-C of a local render: the image and the log of the finished passes.
    out = f.path("int", "cut.exr")
    log = f.path("int", "cut.convergence.csv")
    p = subprocess.Popen([f.exe("tessera"), "render", SMALL, "-o", out, "--spp", "4096",
                          "--pass-spp", "16", "--threads", "1"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=f.dir)
    PROCS.append(p)
    rows = lambda: [l for l in open(log).read().splitlines() if l and not l.startswith("#")][1:] \
        if os.path.exists(log) else []
    wait_until(lambda: len(rows()) >= 2, 120, "two passes in the log")
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    check(p.returncode == 130, "render after Ctrl-C: rc %d %s" % (p.returncode, err))
    check("interrupted" in err and os.path.exists(out), "no image after Ctrl-C: %r" % err)
    h = exr_header(out)
    n = len(rows())
    check(h["tessera.spp"] == ("int", 16 * n) and h["tessera.interrupted"][1] == 1,
          "the image holds %s spp, the log %d passes of 16" % (h["tessera.spp"], n))


def case_job_control(f):
    a, _ = f.submit(SMALL, "--spp", 4, "--name", "first")
    b, _ = f.submit(SMALL, "--spp", 4, "--name", "second")
    r = f.tessera("priority", b, 9, check_rc=0)
    check("priority 9" in r.stdout and f.job(b)["priority"] == 9, r.stdout)
    f.start_worker("w1", threads=2)
    f.wait_state(a, ["done"])
    f.wait_state(b, ["done"])
    check(f.job(b)["started_unix"] <= f.job(a)["started_unix"], "priority 9 did not go first")
    c, _ = f.submit(SMALL, "--spp", 64, "--pass-spp", 1)
    f.tessera("cancel", c, check_rc=0)
    table = f.tessera("jobs", check_rc=0).stdout.splitlines()
    check(table[0].split()[:4] == ["JOB", "STATE", "PRIO", "AGE"], "header %s" % table[0])
    check(all(r.find(" first ") + 1 == table[0].find("NAME") for r in table[1:2]) and
          all(r[table[0].find("STATE"):].split()[0] in ("done", "cancelled") for r in table[1:]),
          "jobs table misaligned:\n%s" % "\n".join(table))
    done = json.loads(f.tessera("jobs", "--state", "done", "--json", check_rc=0).stdout)["jobs"]
    check([j["id"] for j in done] == [a, b], "--state done: %s" % [j["id"] for j in done])
    last = json.loads(f.tessera("jobs", "--limit", 1, "--json", check_rc=0).stdout)["jobs"]
    check([j["id"] for j in last] == [c], "--limit 1: %s" % last)
    both = json.loads(f.tessera("jobs", "--state", "cancelled,done", "--limit", 2, "--json",
                                check_rc=0).stdout)["jobs"]
    check([j["id"] for j in both] == [b, c], "--state cancelled,done --limit 2: %s" % both)
    f.tessera("jobs", "--state", "finished", check_rc=2)
    # Retry the cancelled job: it starts over and finishes with the image of a local render.
    r = json.loads(f.tessera("retry", c, "--json", check_rc=0).stdout)
    check(r["state"] == "queued" and r["units_done"] == 0, "retry: %s" % r)
    f.wait_state(c, ["done"])
    f.tessera("retry", c, check_rc=1)  # a done job: refused
    local_exr, farm_exr = f.path("local.exr"), f.path("farm.exr")
    local_render(f, local_exr, 64, 0, "--pass-spp", 1)
    f.tessera("fetch", c, "-o", farm_exr, check_rc=0)
    same_image(f, farm_exr, local_exr)
    # Delete: gone from the list, its result files too.
    result = f.path("state", "results", a + ".exr")
    check(os.path.exists(result), "no result file for %s" % a)
    r = f.tessera("delete", a, check_rc=0)
    check("deleted" in r.stdout and not os.path.exists(result), r.stdout)
    check(a not in f.tessera("jobs", check_rc=0).stdout, "deleted job still listed")
    f.tessera("status", a, check_rc=4)
    # Worker control by name.
    r = f.tessera("worker", "drain", "w1", check_rc=0)
    check("w1" in r.stdout and "drain" in r.stdout, r.stdout)
    d, _ = f.submit(SMALL, "--spp", 2)
    time.sleep(1.5)  # a lease would have been taken in the worker's poll period
    check(f.job(d)["units_done"] == 0, "a drained worker took work")
    f.tessera("worker", "enable", "w1", check_rc=0)
    f.wait_state(d, ["done"])
    f.tessera("worker", "unblock", "w1", check_rc=0)


def case_resolution(f):
    f.start_worker("w1", threads=2)
    job, r = f.submit(SMALL, "--spp", 2, "--resolution", "32x24", "-o", f.path("r.exr"), wait=True)
    j = f.job(job)
    check(j["width"] == 32 and j["height"] == 24, "submit --resolution: %sx%s" % (j["width"], j["height"]))
    check("aspect" not in r.stderr, "a warning for an unchanged aspect ratio: %r" % r.stderr)
    job, r = f.submit(SMALL, "--spp", 2, "--resolution", "32x32")
    check("changes the aspect ratio" in r.stderr and "64x48" in r.stderr, "no warning: %r" % r.stderr)
    r = run_tessera(f, "render", SMALL, "--spp", 1, "--resolution", "16x16", "-o", f.path("s.exr"))
    check(r.returncode == 0 and "changes the aspect ratio" in r.stderr, r.stderr)


def case_coordinator_help(f):
    r = subprocess.run([f.exe("tessera-coordinator"), "--help"], capture_output=True, text=True)
    text = r.stdout
    for flag, value in (("--lease-ttl-ms", "15000"), ("--unit-seconds", "3"),
                        ("--max-resolution", "16384"), ("--max-spp", "1048576"),
                        ("--max-attempts", "3"), ("--checkpoint-seconds", "30")):
        line = [l for l in text.splitlines() if flag in l]
        check(line and re.search(r"\b%s\b" % re.escape(value), " ".join(line)),
              "--help does not show %s's default %s: %s" % (flag, value, line))


def case_exr_metadata(f):
    f.start_worker("w1", threads=1, delay_ms=200)
    job, _ = f.submit(SMALL, "--spp", 32, "--pass-spp", 2)
    wait_until(lambda: f.job(job)["passes_done"] >= 2, 60, "two passes")
    f.tessera("fetch", job, "--partial", "-o", f.path("partial.exr"), check_rc=0)
    j = f.job(job)
    h = exr_header(f.path("partial.exr"))
    spp = h["samplesPerPixel"]
    check(spp[0] == "int" and h["tessera.spp"][0] == "int", "spp not typed: %s" % h)
    check(2 <= spp[1] <= j["spp_reached"] and spp[1] % 2 == 0 and spp[1] < 32,
          "a partial fetch with %d spp merged says %s" % (j["spp_reached"], spp))
    t = h["renderTimeSeconds"]
    check(t[0] == "float" and 0 < t[1] <= j["render_seconds"], "render time %s" % (t,))
    f.tessera("cancel", job, check_rc=0)
    job, _ = f.submit(SMALL, "--spp", 4, "-o", f.path("final.exr"), wait=True)
    local_render(f, f.path("local.exr"), 4, 0)
    for path in (f.path("final.exr"), f.path("local.exr")):
        h = exr_header(path)
        check(h["Software"][0] == "string" and h["Software"][1].startswith("tessera "),
              "%s: Software %s" % (path, h.get("Software")))
        check(h["DateTime"][0] == "string" and
              re.match(r"\d{4}:\d\d:\d\d \d\d:\d\d:\d\d$", h["DateTime"][1]),
              "%s: DateTime %s" % (path, h.get("DateTime")))
        check(h["samplesPerPixel"] == ("int", 4) and h["renderTimeSeconds"][0] == "float",
              "%s: %s" % (path, h))
        for m in ("worldToCamera", "worldToNDC"):
            check(h[m][0] == "m44f", "%s: %s is %s" % (path, m, h.get(m)))
        # The camera sits at (0, 1.5, 4): world-to-camera takes it to the origin.
        w2c = h["worldToCamera"][1]
        cam = [sum(w2c[4 * i + k] * p for k, p in enumerate((0, 1.5, 4, 1))) for i in range(3)]
        check(max(abs(c) for c in cam) < 1e-4, "%s: camera position maps to %s" % (path, cam))
        # The look-at target (0, 0.5, 0) is the image centre in NDC.
        ndc = h["worldToNDC"][1]
        v = [sum(ndc[4 * i + k] * p for k, p in enumerate((0, 0.5, 0, 1))) for i in range(4)]
        check(abs(v[0] / v[3] - 0.5) < 1e-4 and abs(v[1] / v[3] - 0.5) < 1e-4,
              "%s: the target maps to NDC %s" % (path, [v[0] / v[3], v[1] / v[3]]))
    check(exr_header(f.path("final.exr"))["worldToNDC"] == exr_header(f.path("local.exr"))["worldToNDC"],
          "the farm's and the local render's camera matrices differ")


def case_storage_unavailable(f):
    # A coordinator that cannot write its state folder answers UNAVAILABLE: the CLI says what
    # it said, with exit code 1, not that it cannot reach the coordinator (exit code 3).
    jobs = f.path("state", "jobs")
    shutil.rmtree(jobs, ignore_errors=True)
    open(jobs, "w").write("a file where the jobs' folder belongs\n")
    r = f.tessera("submit", SMALL, "--spp", 1)
    check(r.returncode == 1 and "cannot write its state folder" in r.stderr and
          "cannot reach" not in r.stderr, "storage failing: rc %d %r" % (r.returncode, r.stderr))


if __name__ == "__main__":
    sys.exit(run_cases(globals(), name_prefix="ops-"))
