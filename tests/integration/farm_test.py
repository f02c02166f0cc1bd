#!/usr/bin/env python3
"""Two-process integration tests of the farm (label `integration`).

Each case starts its own coordinator and workers as separate processes on 127.0.0.1
(farm_harness.Farm) and checks what a job goes through: images equal to a local render for
any split, cancel, priorities, killed and failing workers, restarts, blob reuse, target
error, limits, a cut network, metrics. Security is in security_test.py, day-to-day operation
in ops_test.py. Python standard library only.
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools",
                                "python"))
import convergence_log  # noqa: E402
from farm_harness import (Failure, Skip, check, local_render, run_cases,  # noqa: E402
                          same_image, wait_until, with_tokens, write)

ARGS = SMALL = None  # set by run_cases

# ---- cases -------------------------------------------------------------------------------

def case_one_worker(f):
    f.start_worker("w1", threads=2)
    local_render(f, f.path("local.exr"), 8, 7)
    job, r = f.submit(SMALL, "--spp", 8, "--seed", 7, "-o", f.path("farm.exr"), wait=True)
    check(os.path.exists(f.path("farm.png")), "no PNG beside the farm's EXR")
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    j = f.job(job)
    check(j["state"] == "done" and j["units_done"] == j["units_total"] == 4 * 8,
          "unexpected job record %s" % j)
    # fetch gives the same image again, and the read commands work.
    f.tessera("fetch", job, "-o", f.path("fetched.exr"), check_rc=0)
    same_image(f, f.path("fetched.exr"), f.path("local.exr"))
    check(job in f.tessera("jobs", check_rc=0).stdout, "job missing from `tessera jobs`")
    check(len(json.loads(f.tessera("jobs", "--json", check_rc=0).stdout)["jobs"]) == 1,
          "jobs --json")
    check("w1" in f.tessera("workers", check_rc=0).stdout, "worker missing from `tessera workers`")
    # An unknown job is an error of its own (exit code 4), not a crash.
    f.tessera("status", "no-such-job", check_rc=4)


def case_two_workers(f):
    # A small delay per unit keeps both workers busy, so both must take part.
    f.start_worker("w1", threads=1, delay_ms=20)
    f.start_worker("w2", threads=1, delay_ms=20)
    local_render(f, f.path("local.exr"), 8, 11)
    f.submit(SMALL, "--spp", 8, "--seed", 11, "--tile", 16, "-o", f.path("farm.exr"), wait=True)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    w = f.workers_info()
    check(w["w1"]["units_done"] > 0 and w["w2"]["units_done"] > 0,
          "both workers should have rendered units: %s" % w)
    check(w["w1"]["units_done"] + w["w2"]["units_done"] == 12 * 8, "unit count %s" % w)


def case_threads_hold_units(f):
    # A worker with two render threads holds several units at once (one per thread, and as
    # many again queued while units are fast), each rendered by one thread; the image is
    # still the local render's.
    f.start_worker("w1", threads=2, delay_ms=150)
    local_render(f, f.path("local.exr"), 4, 19, "--tile", 16, "--pass-spp", 1)
    job, _ = f.submit(SMALL, "--spp", 4, "--seed", 19, "--tile", 16, "--pass-spp", 1)
    most = 0
    while f.job(job)["state"] != "done":
        most = max(most, f.workers_info()["w1"]["leases"])
        time.sleep(0.05)
    # One unit at a time would show at most 2 (one rendering, one result on its way).
    check(most >= 3, "the worker held at most %d units at once" % most)
    f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    # With the local render's tiles, each unit is exactly what the local render computes for
    # its tile (one thread, the same order of samples), and the merge adds in double: the
    # same bits, whichever order the tiles come back in.
    d = json.loads(f.tessera("diff", f.path("farm.exr"), f.path("local.exr"), "--json",
                             check_rc=0).stdout)
    check(d["differing_pixels"] == 0, "the farm's image is not the local render's bits: %s" % d)
    log = open(f.workers["w1"][1]).read()
    check("event=unit-failed" not in log and "event=result-lost" not in log, "worker log")


def case_fast_units_share_calls(f):
    # Results of fast units travel several to a CompleteWork call (one round trip and one
    # journal sync for them); each is still merged once and the image is the local render's.
    f.start_worker("w1", threads=2)
    local_render(f, f.path("local.exr"), 8, 23, "--tile", 8, "--pass-spp", 1)
    job, _ = f.submit(SMALL, "--spp", 8, "--seed", 23, "--tile", 8, "--pass-spp", 1, "-o",
                      f.path("farm.exr"), wait=True)
    d = json.loads(f.tessera("diff", f.path("farm.exr"), f.path("local.exr"), "--json",
                             check_rc=0).stdout)
    check(d["differing_pixels"] == 0, "the farm's image is not the local render's bits: %s" % d)
    j = f.job(job)
    log = open(f.workers["w1"][1]).read()
    counts = [int(n) for n in re.findall(r"event=results-sent results=(\d+)", log)]
    check(sum(counts) == j["units_total"] == j["units_done"],
          "%d results sent in %d calls for a job of %d units (%d merged)" %
          (sum(counts), len(counts), j["units_total"], j["units_done"]))
    check(max(counts) > 1, "every result went in a call of its own (%d calls)" % len(counts))
    check(j["duplicates_dropped"] == 0 and j["failed_attempts"] == 0, "job record %s" % j)
    check("event=result-lost" not in log and "event=result-refused" not in log, "worker log")


def case_results_carry_the_heartbeat(f):
    # A busy worker's results carry its heartbeat: while they flow it sends (almost) no
    # Heartbeat call of its own, its leases live on, and once idle it beats again. The
    # heartbeat interval is a third of the TTL (500 ms here); the job keeps the worker busy
    # for several seconds, which would be ten or more beats of their own.
    f.start_worker("w1", threads=1, delay_ms=40)
    job, _ = f.submit(SMALL, "--spp", 32, "--pass-spp", 1, "--tile", 32, "-o",
                      f.path("farm.exr"), wait=True)
    j = f.job(job)
    check(j["state"] == "done" and j["units_done"] == j["units_total"], "job record %s" % j)
    log_path = f.workers["w1"][1]
    lines = open(log_path).read().splitlines()
    sent = [i for i, line in enumerate(lines) if "event=results-sent" in line]
    check(len(sent) >= 20, "only %d result calls for %d units" % (len(sent), j["units_total"]))
    beats = [i for i, line in enumerate(lines[sent[0]:sent[-1]]) if "event=heartbeat-sent" in line]
    check(len(beats) <= 2, "%d heartbeat calls between the first and the last of %d result "
          "calls" % (len(beats), len(sent)))
    check("event=lease-expired" not in open(f.coord_log).read(), "a lease expired")
    wait_until(lambda: "event=heartbeat-sent" in "\n".join(open(log_path).read().splitlines()
                                                           [sent[-1]:]),
               30, "the idle worker's heartbeat")


def case_tiles_and_passes(f):
    f.start_worker("w1", threads=2)
    local_render(f, f.path("local.exr"), 16, 5)
    for tile in (16, 32, 64):
        for pass_spp in (1, 4, 16):
            out = f.path("farm-%d-%d.exr" % (tile, pass_spp))
            f.submit(SMALL, "--spp", 16, "--seed", 5, "--tile", tile, "--pass-spp", pass_spp,
                     "-o", out, wait=True)
            same_image(f, out, f.path("local.exr"))


def case_cancel(f):
    f.start_worker("w1", threads=1, delay_ms=50)
    job, _ = f.submit(SMALL, "--spp", 16, "--pass-spp", 1)
    wait_until(lambda: f.job(job)["units_done"] >= 2, 60, "some units to complete")
    out = f.tessera("cancel", job, check_rc=0).stdout
    check("cancelled" in out, "cancel printed %r" % out)
    j = f.job(job)
    check(j["state"] == "cancelled" and j["units_leased"] == 0, "after cancel: %s" % j)
    done = j["units_done"]
    check(done < j["units_total"], "the job finished before it was cancelled")
    time.sleep(0.5)
    check(f.job(job)["units_done"] == done, "units were merged after the cancel")
    f.tessera("watch", job, check_rc=1)           # a cancelled job is exit code 1
    f.tessera("fetch", job, "-o", f.path("x.exr"), check_rc=1)  # no final image
    f.tessera("fetch", job, "--partial", "-o", f.path("partial.exr"), check_rc=0)
    # The worker is free again: a new job completes.
    f.submit(SMALL, "--spp", 2, "-o", f.path("after.exr"), wait=True)


def case_priorities(f):
    # Both jobs are queued before a worker exists, so the order does not depend on how fast
    # processes start: every unit of the high-priority job goes before any of the low one.
    low, _ = f.submit(SMALL, "--spp", 16, "--pass-spp", 1, "--priority", 0)
    high, _ = f.submit(SMALL, "--spp", 8, "--pass-spp", 1, "--priority", 10)
    f.start_worker("w1", threads=1, delay_ms=20)
    jh = f.wait_state(high, ["done"])
    jl = f.wait_state(low, ["done"])
    # The worker logs its units in the order the coordinator leased them (it holds a few at
    # once and sends a result while it renders the next, so the high job's last merge may
    # come after the low job's first lease): every high unit goes first.
    leased = re.findall(r"job=(\S+) unit=\d+ lease=\S+ event=leased", open(f.workers["w1"][1]).read())
    # (At least: a lease that expires on a loaded machine is leased again.)
    check(leased.count(high) >= 4 * 8 and leased.count(low) >= 4 * 16, "leases: %s" % leased)
    check(max(i for i, j in enumerate(leased) if j == high) < leased.index(low),
          "a low-priority unit was leased before the high job's last one: %s" % leased)
    check(jh["started_unix"] <= jl["started_unix"], "the low job started first: %s %s" % (jh, jl))
    # Pass-major: on a single worker, every tile of pass p is merged before pass p+1.
    evs = [json.loads(l) for l in f.tessera("watch", high, "--json", check_rc=0).stdout.splitlines()]
    passes = [e["pass"] for e in evs if e["kind"] == "unit"]
    check(passes == sorted(passes) and len(passes) == 4 * 8,
          "units were not merged pass by pass: %s" % passes)
    # Equal priorities share a worker unit by unit, and it loads each scene once.
    f.stop_worker("w1")
    a, _ = f.submit(SMALL, "--spp", 8, "--pass-spp", 1)
    b, _ = f.submit(SMALL, "--spp", 8, "--pass-spp", 1)
    f.start_worker("w2", threads=1)
    ja, jb = f.wait_state(a, ["done"]), f.wait_state(b, ["done"])
    check(jb["started_unix"] < ja["finished_unix"] and ja["started_unix"] < jb["finished_unix"],
          "equal priorities did not share the worker: %s %s" % (ja, jb))
    loads = open(f.workers["w2"][1]).read().count("event=scene-loaded")
    check(loads == 2, "the worker loaded scenes %d times for 2 jobs" % loads)


def worker_killed_mid_lease(f, spp, seed, extra=(), submit_only=()):
    """A worker killed (SIGKILL) while it holds a lease: its lease expires, another worker
    renders the unit, and the image is the local render's. Returns the job."""
    # The doomed worker sleeps 3 s per unit, so it surely holds a lease when it is killed.
    f.start_worker("doomed", threads=1, delay_ms=3000)
    local_render(f, f.path("local.exr"), spp, seed, *extra)
    job, _ = f.submit(SMALL, "--spp", spp, "--seed", seed, *extra, *submit_only)
    wait_until(lambda: f.workers_info().get("doomed", {}).get("leases", 0) > 0, 30,
               "the doomed worker to hold a lease")
    f.workers["doomed"][0].kill()  # SIGKILL
    f.workers["doomed"][0].wait()
    f.start_worker("healthy", threads=2)
    f.wait_state(job, ["done"], timeout=120)
    f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    log = open(f.coord_log).read()
    check("event=lease-expired" in log, "the killed worker's lease was not expired")
    del f.workers["doomed"]
    return job


def case_worker_killed(f):
    worker_killed_mid_lease(f, 4, 9, submit_only=("--pass-spp", 2))


def case_worker_sigterm(f):
    # SIGTERM mid-lease: the worker finishes its unit, returns it, and exits 0; nothing is
    # requeued by expiry.
    f.start_worker("w1", threads=1, delay_ms=1500)
    job, _ = f.submit(SMALL, "--spp", 2, "--pass-spp", 1)
    wait_until(lambda: f.workers_info().get("w1", {}).get("leases", 0) > 0, 30,
               "the worker to hold a lease")
    f.stop_worker("w1")  # SIGTERM, expects exit code 0
    j = f.job(job)
    check(j["units_done"] == 1 and j["units_leased"] == 0,
          "the unit in hand at SIGTERM was not returned: %s" % j)
    check("event=lease-expired" not in open(f.coord_log).read(), "a lease expired")
    f.start_worker("w2", threads=2)
    f.wait_state(job, ["done"])


def case_late_duplicate(f):
    # A worker frozen (SIGSTOP) mid-lease loses its lease after the TTL; when it resumes and
    # returns its result, the coordinator drops it and counts it.
    f.start_worker("frozen", threads=1, delay_ms=1500)
    local_render(f, f.path("local.exr"), 4, 13)
    job, _ = f.submit(SMALL, "--spp", 4, "--seed", 13, "--pass-spp", 2)
    wait_until(lambda: f.workers_info().get("frozen", {}).get("leases", 0) > 0, 30,
               "the worker to hold a lease")
    frozen = f.workers["frozen"][0]
    frozen.send_signal(signal.SIGSTOP)
    try:
        f.start_worker("healthy", threads=2)
        f.wait_state(job, ["done"], timeout=60)
    finally:
        frozen.send_signal(signal.SIGCONT)
    wait_until(lambda: f.job(job)["duplicates_dropped"] >= 1, 30, "the late result to be dropped")
    f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))


def case_missing_mesh(f):
    f.start_worker("w1")
    d = f.path("broken")
    os.makedirs(d)
    xml = open(SMALL).read().replace("meshes/box.obj", "meshes/missing.obj")
    shutil.copytree(os.path.join(os.path.dirname(SMALL), "meshes"), os.path.join(d, "meshes"))
    open(os.path.join(d, "broken.xml"), "w").write(xml)
    r = f.tessera("submit", os.path.join(d, "broken.xml"), check_rc=2)
    check("missing.obj" in r.stderr and "cannot be submitted" in r.stderr,
          "unclear message: %r" % r.stderr)
    check(re.search(r"broken\.xml:\d+:\d+", r.stderr) or "missing.obj" in r.stderr,
          "no location in %r" % r.stderr)
    blobs = os.listdir(f.path("state", "blobs"))
    check(blobs == [], "blobs were uploaded for a scene that failed to submit: %s" % blobs)
    check(json.loads(f.tessera("jobs", "--json", check_rc=0).stdout)["jobs"] == [],
          "a job was created")
    # An unreachable coordinator is exit code 3.
    r = subprocess.run([f.exe("tessera"), "jobs", "--coordinator", "127.0.0.1:1"],
                       capture_output=True, text=True)
    check(r.returncode == 3, "unreachable coordinator gave exit code %d" % r.returncode)


def case_worker_failure(f):
    worker_failure(f, 1)


def case_worker_failure_threads(f):
    # Both render threads fail the scene at once: one failure is counted per round, the
    # other unit is given back, so one unit's three attempts fail the job as with one thread.
    worker_failure(f, 2)


def worker_failure(f, threads):
    f.start_worker("w1", threads=threads)
    d = f.path("bad")
    os.makedirs(d)
    xml = open(SMALL).read().replace('<bsdf type="diffuse">\n      <color name="albedo" '
                                     'value="0.8, 0.3, 0.2"/>',
                                     '<bsdf type="no_such_bsdf">\n      <color name="albedo" '
                                     'value="0.8, 0.3, 0.2"/>')
    check("no_such_bsdf" in xml, "test scene edit failed")
    shutil.copytree(os.path.join(os.path.dirname(SMALL), "meshes"), os.path.join(d, "meshes"))
    open(os.path.join(d, "bad.xml"), "w").write(xml)
    # Checked here it fails at submit; unchecked, it reaches the workers and fails there.
    f.tessera("submit", os.path.join(d, "bad.xml"), check_rc=2)
    r = f.tessera("submit", os.path.join(d, "bad.xml"), "--no-validate", "--spp", 2, "--wait",
                  check_rc=1)
    check("failed 3 times" in r.stderr and "unknown bsdf type" in r.stderr and
          "no_such_bsdf" in r.stderr and "bad.xml:" in r.stderr,
          "the job's error does not carry the worker's message: %r" % r.stderr)
    job = r.stdout.strip().splitlines()[0]
    j = f.job(job)
    check(j["state"] == "failed" and j["failed_attempts"] == 3, "job record %s" % j)


GUIDED = ("--integrator", "path_guided")


def guided_scene(f, min_gain):
    """The small scene with path_guided and its `minGain`, in a folder of the case's own."""
    folder = f.path("guided-scene")
    shutil.copytree(os.path.dirname(SMALL), folder)
    xml = open(SMALL).read().replace(
        '<integrator type="direct_mis"/>',
        '<integrator type="path_guided"><float name="minGain" value="%g"/></integrator>' % min_gain)
    check("path_guided" in xml, "the small scene's integrator line moved")
    path = os.path.join(folder, "small.xml")
    with open(path, "w") as out:
        out.write(xml)
    return path


def guided_job_record(f, job, iterations=3):
    # The job's record and the coordinator's log agree on what the training did: every
    # iteration learnt a guide, except a last one whose guide did not pay.
    j = f.job(job)
    left_out = bool(j.get("training_guide_left_out", False))
    check(j["state"] == "done" and j["training_iterations"] == iterations and
          j["training_iterations_done"] == iterations and j["training_cpu_seconds"] > 0,
          "the job's training: %s" % j)
    log = open(f.coord_log).read()
    check(log.count("job=%s event=guide-learnt" % job) == iterations - left_out and
          log.count("job=%s event=guide-left-out" % job) == left_out, "guides learnt: %s" %
          re.findall(r"event=guide-(?:learnt|left-out).*", log))
    return left_out


def case_guided_two_workers(f):
    # A path_guided job trains its guide across the farm, iteration by iteration, and its
    # image is the local render's exactly: the statistics are integer sums, the same for any
    # split. 64 spp train 1 + 2 + 4 spp; minGain 0 keeps the guide whatever it gains.
    scene = guided_scene(f, 0)
    f.start_worker("w1", threads=1, delay_ms=20)
    f.start_worker("w2", threads=1, delay_ms=20)
    f.tessera("render", scene, "-o", f.path("local.exr"), "--spp", 64, "--seed", 5,
              "--threads", 2, check_rc=0)
    job, _ = f.submit(scene, "--spp", 64, "--seed", 5, "--tile", 16, "-o", f.path("farm.exr"),
                      wait=True)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    check(not guided_job_record(f, job), "minGain 0 keeps the guide")
    w = f.workers_info()
    check(w["w1"]["units_done"] > 0 and w["w2"]["units_done"] > 0,
          "both workers should have rendered units: %s" % w)
    # Training units are 12 tiles per iteration, beside the image's 12 x 8.
    check(w["w1"]["units_done"] + w["w2"]["units_done"] == 12 * 3 + 12 * 8, "unit count %s" % w)
    fetched = sum(len(re.findall(r"event=guide-fetched", open(w_[1]).read()))
                  for w_ in f.workers.values())
    check(fetched >= 3, "each learnt guide is fetched: %d fetches" % fetched)
    # Its convergence log says how long training took, and its rows' times include it.
    f.tessera("fetch", job, "--log", "-o", f.path("fetched.exr"), check_rc=0)
    log = convergence_log.read(f.path("fetched.convergence.csv"))
    trained = float(log.meta["training_seconds"])
    check(trained > 0 and all(r["seconds"] >= trained for r in log.rows),
          "training in the log: %s" % log.meta)


def case_guided_left_out(f):
    # A guide that does not pay (no guide cuts 99%) ends the training at the third of its
    # four iterations (128 spp train 1 + 2 + 4 + 8), on the farm as locally, and the
    # image's units render without a guide: the local image exactly, which is path_mis's.
    scene = guided_scene(f, 0.99)
    f.start_worker("w1", threads=2)
    r = f.tessera("render", scene, "-o", f.path("local.exr"), "--spp", 128, "--seed", 4,
                  "--threads", 2, check_rc=0)
    check("training: ended after 3 of 4 iterations" in r.stderr, "local: %r" % r.stderr)
    f.tessera("render", scene, "-o", f.path("path_mis.exr"), "--spp", 128, "--seed", 4,
              "--threads", 2, "--integrator", "path_mis", check_rc=0)
    job, _ = f.submit(scene, "--spp", 128, "--seed", 4, "-o", f.path("farm.exr"), wait=True)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    same_image(f, f.path("farm.exr"), f.path("path_mis.exr"))
    check(guided_job_record(f, job, iterations=3), "the guide should have been left out")
    r = f.tessera("status", job, check_rc=0)
    check("guide did not pay" in r.stdout, "status: %r" % r.stdout)
    # A schedule too short to reach the third iteration (32 spp train 1 + 2) is judged at
    # its last, alike.
    r = f.tessera("render", scene, "-o", f.path("short.exr"), "--spp", 32, "--seed", 4,
                  "--threads", 2, check_rc=0)
    check("training: ended after 2 of 2 iterations" in r.stderr, "short: %r" % r.stderr)
    job, _ = f.submit(scene, "--spp", 32, "--seed", 4, "-o", f.path("short-farm.exr"), wait=True)
    same_image(f, f.path("short-farm.exr"), f.path("short.exr"))
    check(guided_job_record(f, job, iterations=2), "the short job's guide should be left out")


def case_guided_worker_killed(f):
    # A worker killed mid-iteration: its training unit's lease expires and another worker
    # renders it; nothing it recorded counts twice or is lost.
    guided_job_record(f, worker_killed_mid_lease(f, 64, 9, extra=GUIDED))


def case_guided_coordinator_restart(f):
    # The guide is not journaled: a coordinator killed mid-job trains again after its restart,
    # learns the same guide, and the image units merged before it stay valid.
    scene = guided_scene(f, 0)
    f.start_worker("w1", threads=1, delay_ms=150)
    f.tessera("render", scene, "-o", f.path("local.exr"), "--spp", 64, "--seed", 3,
              "--threads", 2, check_rc=0)
    job, _ = f.submit(scene, "--spp", 64, "--seed", 3)
    wait_until(lambda: f.job(job)["units_done"] >= 6, 60, "image units to be merged")
    addr = f.addr
    f.coord.kill()
    f.coord.wait()
    f.start_coordinator(addr)
    f.wait_state(job, ["done"], timeout=120)
    f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))


def case_blob_reuse(f):
    cache = f.path("shared-cache")
    f.start_worker("w1", threads=2, cache=cache)
    _, r1 = f.submit(SMALL, "--spp", 2, "-o", f.path("a.exr"), wait=True)
    check("uploaded 4 of 4 files" in r1.stderr, "first upload: %r" % r1.stderr)
    _, r2 = f.submit(SMALL, "--spp", 4, "--seed", 3, "-o", f.path("b.exr"), wait=True)
    check("uploaded 0 of 4 files (0 of" in r2.stderr, "second upload: %r" % r2.stderr)
    # Exactly the scene's files are on the coordinator: not the unrelated file beside them.
    blobs = sorted(os.listdir(f.path("state", "blobs")))
    check(len(blobs) == 4, "coordinator blobs: %s" % blobs)
    log = open(f.workers["w1"][1]).read()
    fetched = re.findall(r"event=scene-files fetched=(\d+) cached=(\d+)", log)
    check(fetched == [("4", "0"), ("0", "4")], "worker cache use: %s" % fetched)
    # A worker restarted on the same cache fetches nothing either.
    f.stop_worker("w1")
    f.start_worker("w1b", threads=2, cache=cache)
    f.submit(SMALL, "--spp", 1, "-o", f.path("c.exr"), wait=True)
    log = open(f.workers["w1b"][1]).read()
    check(re.findall(r"event=scene-files fetched=(\d+)", log) == ["0"], "restarted cache reuse")


def case_coordinator_restart(f):
    # The worker outlives its coordinator: it retries with backoff while it is away and
    # registers again with the new one (which has forgotten it).
    f.start_worker("w1", threads=2)
    f.submit(SMALL, "--spp", 2, "-o", f.path("a.exr"), wait=True)
    addr = f.addr
    f.coord.send_signal(signal.SIGTERM)
    check(f.coord.wait(timeout=15) == 0, "coordinator exit code")
    r = f.tessera("jobs")
    check(r.returncode == 3, "`tessera jobs` with no coordinator exited %d" % r.returncode)
    time.sleep(1.0)  # the worker's polls fail meanwhile
    f.start_coordinator(addr)
    check(f.addr == addr, "the coordinator came back on another address")
    local_render(f, f.path("local.exr"), 4, 21)
    f.submit(SMALL, "--spp", 4, "--seed", 21, "-o", f.path("b.exr"), wait=True)
    same_image(f, f.path("b.exr"), f.path("local.exr"))
    log = open(f.workers["w1"][1]).read()
    check(log.count("event=registered") == 2, "the worker did not register again")
    check(f.workers["w1"][0].poll() is None, "the worker died with its coordinator")


# ---- target error --------------------------------------------------------------------

def loglog_x_at(rows, y):
    """The x at which the curve of (x, y) rows first falls to y, interpolated in log-log."""
    import math
    for (x0, y0), (x1, y1) in zip(rows, rows[1:]):
        if y0 >= y >= y1 and y0 > 0 and y1 > 0 and y0 != y1:
            t = (math.log(y) - math.log(y0)) / (math.log(y1) - math.log(y0))
            return math.exp(math.log(x0) + t * (math.log(x1) - math.log(x0)))
    return None


def case_target_error(f):
    # The project's Cornell box at 64x64 (direct_mis, 16-pixel tiles, passes of 1 spp): the
    # farm renders each tile until the image's estimated relMSE is about E. The final true
    # relMSE, against a 1536-spp reference of another seed with its own noise removed, must be
    # within 20% of E, with fewer samples than a uniform render needs for that error.
    E = 3e-3
    cbox = os.path.join(os.path.dirname(ARGS.scenes.rstrip("/")), "..", "..", "scenes", "cbox")
    cbox = os.path.normpath(cbox)
    shutil.copytree(os.path.join(cbox, "meshes"), f.path("meshes"))
    xml = open(os.path.join(cbox, "cbox-diffuse.xml")).read()
    for k in ("width", "height"):
        xml = xml.replace('name="%s" value="256"' % k, 'name="%s" value="64"' % k)
    scene = write(f.path("cbox64.xml"), xml)
    f.tessera("render", scene, "--spp", 1536, "--seed", 1000003, "--threads", 2,
              "--write-halves", "--no-log", "-o", f.path("ref.exr"), check_rc=0, timeout=300)
    f.start_worker("w1", threads=1)
    f.start_worker("w2", threads=1)
    job, r = f.submit(scene, "--target-error", E, "--max-spp", 256, "--pass-spp", 1, "--tile",
                      16, "--seed", 7, "-o", f.path("adaptive.exr"), wait=True)
    j = f.job(job)
    check(j["state"] == "done", "job record %s" % j)
    # The uniform curve: true error against spp, same seed, one log row per pass.
    f.tessera("render", scene, "--spp", 48, "--pass-spp", 1, "--seed", 7, "--threads", 2,
              "--tile", 16, "--reference", f.path("ref.exr"), "--log", f.path("uniform.csv"),
              "-o", f.path("uniform.exr"), check_rc=0, timeout=300)
    log = convergence_log.read(f.path("uniform.csv"))
    rows, self_relmse = [(r["spp"], r["relmse"]) for r in log.rows], log.self_relmse()
    check(self_relmse > 0 and self_relmse < 0.01 * E,
          "reference self relMSE %g is not below 1%% of E" % self_relmse)
    d = json.loads(f.tessera("diff", f.path("adaptive.exr"), f.path("ref.exr"), "--json",
                             check_rc=0).stdout)
    true = d["relmse"] - self_relmse
    pixels = 64 * 64
    uniform_spp = loglog_x_at([(x, y - self_relmse) for x, y in rows], true)
    check(uniform_spp is not None, "the uniform render never reached %g by 48 spp" % true)
    samples = j["samples_total"]
    print("target %.3g: farm true relMSE %.4g (estimated %.4g), %d samples (%.2f spp mean, "
          "%d-%d per tile); uniform needs %.2f spp = %.0f samples: %.1f%% fewer" %
          (E, true, j["error_estimate"], samples, samples / pixels, j["spp_reached"],
           j["spp_max_reached"], uniform_spp, uniform_spp * pixels,
           100 * (1 - samples / (uniform_spp * pixels))))
    check(abs(true / E - 1) <= 0.2, "true relMSE %g is not within 20%% of %g" % (true, E))
    check(samples < uniform_spp * pixels, "no fewer samples than a uniform render")
    check(j["spp_max_reached"] > j["spp_reached"], "every tile got the same samples")


# ---- fault injection: kill -9 of workers and of the coordinator ----------------

def log_units(path, job, event):
    """Unit ids of `event` lines of one job in a coordinator or worker log."""
    pat = re.compile(r"job=%s unit=(\d+) .*event=%s\b" % (re.escape(job), event))
    out = []
    for line in open(path, errors="replace"):
        m = pat.search(line)
        if m:
            out.append(int(m.group(1)))
    return out


def case_worker_kill9_loop(f):
    # One of two workers is killed with SIGKILL at 10 random moments during one job and
    # started again each time; the job completes with the image of a fault-free render.
    import random
    rnd = random.Random(20261212)
    f.start_worker("steady", threads=1, delay_ms=100)
    f.start_worker("victim", threads=1, delay_ms=100)
    local_render(f, f.path("local.exr"), 48, 17, "--tile", 16, "--pass-spp", 2)
    job, _ = f.submit(SMALL, "--spp", 48, "--seed", 17, "--tile", 16, "--pass-spp", 2)
    kills = 0
    while kills < 10:
        time.sleep(rnd.uniform(0.1, 0.6))
        if f.job(job)["state"] == "done":
            break
        p = f.workers["victim"][0]
        p.kill()
        p.wait(timeout=10)
        kills += 1
        f.start_worker("victim", threads=1, delay_ms=100)
    check(kills == 10, "the job ended after %d kills: make it longer" % kills)
    f.wait_state(job, ["done"], timeout=120)
    f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    print("10 kills survived; %d late results dropped" % f.job(job)["duplicates_dropped"])


def case_coordinator_kill9(f):
    # SIGKILL to the coordinator mid-job, then a new one on the same state and address: the
    # job completes with the fault-free image, and no unit the first one had merged (from its
    # checkpoint or its journal) is merged or rendered again.
    coordinator_kill9(f, fast=False)


def case_coordinator_kill9_fast_units(f):
    # The same with units fast enough that results share calls (a few milliseconds each, so
    # that the job outlasts the first checkpoint on any machine): the batches on their way at
    # the crash are refused as unknown by the new coordinator, and their units rendered again.
    coordinator_kill9(f, fast=True)


def coordinator_kill9(f, fast):
    f.coord_args += ["--checkpoint-seconds", "1"]
    f.coord.send_signal(signal.SIGTERM)
    f.coord.wait(timeout=15)
    f.start_coordinator(f.addr)
    threads, delay_ms = (2, 3) if fast else (1, 80)
    f.start_worker("w1", threads=threads, delay_ms=delay_ms)
    f.start_worker("w2", threads=threads, delay_ms=delay_ms)
    tile, spp, pass_spp = (16, 2048, 8) if fast else (16, 16, 2)
    local_render(f, f.path("local.exr"), spp, 23, "--tile", tile, "--pass-spp", pass_spp)
    t0 = time.time()
    job, _ = f.submit(SMALL, "--spp", spp, "--seed", 23, "--tile", tile, "--pass-spp", pass_spp)
    total = f.job(job)["units_total"]
    # Past the first checkpoint (1 s) and well into the job.
    wait_until(lambda: f.job(job)["units_done"] >= total // 2 and time.time() - t0 > 1.5, 60,
               "half of the units")
    time.sleep(0.3)
    f.coord.kill()
    f.coord.wait(timeout=10)
    before = open(f.coord_log).read().count("\n")
    f.start_coordinator(f.addr)
    f.wait_state(job, ["done"], timeout=120)
    f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))

    lines = open(f.coord_log).read().splitlines(True)
    first, second = f.path("run1.log"), f.path("run2.log")
    write(first, "".join(lines[:before]))
    write(second, "".join(lines[before:]))
    merged1, merged2 = log_units(first, job, "merged"), log_units(second, job, "merged")
    # Merged and on disk before the crash: a unit merged but not yet synced then was never
    # acknowledged, and is rendered and merged again after the restart.
    durable1 = log_units(first, job, "durable")
    check(set(durable1) <= set(merged1), "a unit was durable without being merged")
    replayed = log_units(second, job, "replayed")
    resumed = [l for l in lines[before:] if "event=resumed" in l and job in l]
    check(resumed, "the second coordinator did not resume the job")
    from_checkpoint = int(re.search(r"from_checkpoint=(\d+)", resumed[0]).group(1))
    check(len(set(merged2)) == len(merged2), "a unit was merged twice after the restart")
    check(not set(merged2) & (set(durable1) | set(replayed)),
          "units on disk before the crash were merged again: %s" %
          sorted(set(merged2) & (set(durable1) | set(replayed))))
    check(from_checkpoint + len(replayed) + len(merged2) == total,
          "checkpoint %d + replayed %d + merged after %d != %d units" %
          (from_checkpoint, len(replayed), len(merged2), total))
    check(from_checkpoint > 0, "no checkpoint was taken before the crash")
    # Renders: every unit once, plus at most what each worker held at the crash: with slow
    # units the unit it rendered, one queued behind it and a result on its way.
    renders = sum(len(log_units(l, job, "leased")) for _, l in f.workers.values())
    if not fast:
        check(renders <= total + 3 * len(f.workers),
              "%d renders for %d units with %d workers" % (renders, total, len(f.workers)))
    else:
        batched = [int(n) for _, l in f.workers.values()
                   for n in re.findall(r"event=results-sent results=(\d+)", open(l).read())]
        check(batched and max(batched) > 1, "no results shared a call: %s" % batched[:20])
    print("kill -9 at %d/%d merged: %d from the checkpoint, %d replayed from the journal, "
          "%d merged after the restart, %d renders in all" %
          (len(merged1), total, from_checkpoint, len(replayed), len(merged2), renders))


def case_limits(f):
    # Every limit is a flag, and a request beyond one is refused with a message naming it.
    def restart(*args):
        f.coord.send_signal(signal.SIGTERM)
        check(f.coord.wait(timeout=15) == 0, "coordinator exit code")
        f.coord_args = list(args)
        f.start_coordinator(f.addr)

    def refused(want, *args):
        r = f.tessera("submit", SMALL, *args)
        check(r.returncode != 0 and want in r.stderr,
              "submit %s: rc %d, %s" % (" ".join(map(str, args)), r.returncode, r.stderr))

    restart("--max-spp", "64", "--max-jobs-per-client", "1", "--max-resolution", "64")
    refused("--max-spp", "--spp", 128)
    first, _ = f.submit(SMALL, "--spp", 4)  # no worker: it stays queued
    refused("--max-jobs-per-client", "--spp", 4)
    f.tessera("cancel", first, check_rc=0)
    second, _ = f.submit(SMALL, "--spp", 4)
    f.tessera("cancel", second, check_rc=0)
    restart("--max-resolution", "32")
    refused("--max-resolution", "--spp", 4)
    restart("--max-job-bytes", "100")
    refused("--max-job-bytes", "--spp", 4)
    restart("--max-files-per-job", "1")
    refused("--max-files-per-job", "--spp", 4)
    # A fresh state, so that the scene's files must be uploaded again.
    f.coord.send_signal(signal.SIGTERM)
    f.coord.wait(timeout=15)
    shutil.rmtree(f.path("state"))
    f.coord_args = ["--max-blob-bytes", "100"]
    f.start_coordinator(f.addr)
    refused("--max-blob-bytes", "--spp", 4)
    # A bad limit value is refused at start.
    r = subprocess.run([f.exe("tessera-coordinator"), "--listen", "127.0.0.1:0", "--state",
                        f.path("state2"), "--max-spp", "0"], capture_output=True, text=True,
                       timeout=30)
    check(r.returncode == 2 and "max-spp" in r.stderr, "--max-spp 0: %d %s" % (r.returncode, r.stderr))


def sh(*cmd):
    r = subprocess.run(list(cmd), capture_output=True, text=True)
    if r.returncode != 0:
        raise Failure("%s: %s" % (" ".join(cmd), r.stderr.strip()))


def case_network_cut(f):
    # A worker in its own network namespace, joined to the host by a veth pair, is cut off
    # (the host end goes down) while it holds a lease: the lease expires, the unit is
    # requeued and rendered by a worker on the host, and the image is the fault-free one.
    if os.geteuid() != 0 or shutil.which("ip") is None:
        raise Skip("needs root and iproute2's `ip` to make a network namespace")
    tag = "%x" % (os.getpid() & 0xfff)
    ns, host_if, ns_if = "tsn" + tag, "tsh" + tag, "tsn" + tag
    subnet = "10.%d.%d" % (200 + (os.getpid() >> 8) % 50, os.getpid() % 250)
    r = subprocess.run(["ip", "netns", "add", ns], capture_output=True, text=True)
    if r.returncode != 0:
        raise Skip("cannot make a network namespace here: " + r.stderr.strip())
    try:
        sh("ip", "link", "add", host_if, "type", "veth", "peer", "name", ns_if, "netns", ns)
        sh("ip", "addr", "add", subnet + ".1/30", "dev", host_if)
        sh("ip", "link", "set", host_if, "up")
        sh("ip", "netns", "exec", ns, "ip", "addr", "add", subnet + ".2/30", "dev", ns_if)
        sh("ip", "netns", "exec", ns, "ip", "link", "set", ns_if, "up")
        sh("ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up")
        with_tokens(f)
        f.start_coordinator("0.0.0.0:0")
        port = f.addr.rsplit(":", 1)[1]
        f.addr = "127.0.0.1:" + port
        local_render(f, f.path("local.exr"), 4, 29)
        f.start_worker("isolated", threads=1, delay_ms=2000, prefix=["ip", "netns", "exec", ns],
                       addr="%s.1:%s" % (subnet, port))
        job, _ = f.submit(SMALL, "--spp", 4, "--seed", 29, "--pass-spp", 2)
        wait_until(lambda: f.workers_info().get("isolated", {}).get("leases", 0) > 0, 30,
                   "the isolated worker to hold a lease")
        sh("ip", "link", "set", host_if, "down")
        f.start_worker("host", threads=2)
        f.wait_state(job, ["done"], timeout=60)
        log = open(f.coord_log).read()
        check(re.search(r"worker=\S+ lease=\S+ event=lease-expired", log),
              "no lease expired in the coordinator's log")
        f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
        same_image(f, f.path("farm.exr"), f.path("local.exr"))
        p = f.workers.pop("isolated")[0]
        p.kill()
        p.wait(timeout=10)
    finally:
        subprocess.run(["ip", "link", "del", host_if], capture_output=True)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def case_coordinator_metrics(f):
    # `--metrics-listen` serves only /metrics (no dashboard, no API) and its counters move.
    import urllib.request
    import urllib.error
    f.coord_args = ["--metrics-listen", "127.0.0.1:0"]
    f.coord.send_signal(signal.SIGTERM)
    f.coord.wait(timeout=15)
    f.start_coordinator(f.addr)
    m = wait_until(lambda: re.search(r"event=metrics-listening addr=(\S+)",
                                     open(f.coord_log).read()), 20, "the metrics address")
    url = "http://%s" % m.group(1)

    def scrape():
        text = urllib.request.urlopen(url + "/metrics", timeout=10).read().decode()
        values = {}
        for line in text.splitlines():
            if line and not line.startswith("#"):
                name, value = line.rsplit(" ", 1)
                values[name] = float(value)
        return values

    before = scrape()
    check(before.get("tessera_merges_total") == 0, "merges before any job: %s" % before)
    f.start_worker("w1", threads=2)
    job, _ = f.submit(SMALL, "--spp", 4, wait=True)
    after = scrape()
    units = f.job(job)["units_total"]
    check(after.get("tessera_merges_total") == units,
          "merges %s after a job of %d units" % (after.get("tessera_merges_total"), units))
    try:
        urllib.request.urlopen(url + "/api/jobs", timeout=10)
        raise Failure("the metrics port serves the API")
    except urllib.error.HTTPError as e:
        check(e.code == 404, "the metrics port answered /api/jobs with %d" % e.code)


if __name__ == "__main__":
    sys.exit(run_cases(globals(), ttl_ms={"worker_killed": 1000, "late_duplicate": 800,
                                          "results_carry_the_heartbeat": 1500},
                       no_start={"network_cut"}))
