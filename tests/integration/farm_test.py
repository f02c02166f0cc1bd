#!/usr/bin/env python3
"""Two-process integration tests of the farm (label `integration`).

Each case starts its own coordinator (port 0, the bound port read from --port-file) and
workers as separate processes on 127.0.0.1, drives them with the `tessera` client, and stops
every process it started, also when the case fails (try/finally, plus SIGTERM/atexit).
Images are compared with tessera-compare-exr: 1e-5 relative per pixel and channel.
Python standard library only.
"""
import argparse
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
from procs import PROCS, Failure, check, kill_all, wait_until  # noqa: E402,F401

ARGS = None


class Farm:
    def __init__(self, name, ttl_ms=3000, max_attempts=3, start=True):
        self.dir = os.path.join(ARGS.work, name)
        shutil.rmtree(self.dir, ignore_errors=True)
        os.makedirs(self.dir)
        self.bin = ARGS.bin
        self.workers = {}
        self.ttl_ms, self.max_attempts = ttl_ms, max_attempts
        self.coord_log = os.path.join(self.dir, "coordinator.log")
        # Extra flags for every coordinator start, and for the client and the workers
        # (tokens, TLS): cases that test security set them before starting.
        self.coord_args, self.client_args, self.worker_args = [], [], []
        self.client_env, self.worker_env = {}, {}
        self.scheme = ""
        if start:
            self.start_coordinator("127.0.0.1:0")

    def start_coordinator(self, listen):
        port_file = os.path.join(self.dir, "port")
        if os.path.exists(port_file):
            os.remove(port_file)
        self.coord = self._spawn(
            [self.exe("tessera-coordinator"), "--listen", listen, "--state",
             os.path.join(self.dir, "state"), "--port-file", port_file, "--lease-ttl-ms",
             str(self.ttl_ms), "--max-attempts", str(self.max_attempts), "--log-level", "debug"]
            + self.coord_args,
            self.coord_log, append=True)
        wait_until(lambda: os.path.exists(port_file) or self.coord.poll() is not None, 20,
                   "the coordinator's port")
        check(self.coord.poll() is None, "the coordinator exited at start")
        self.addr = "127.0.0.1:" + open(port_file).read().strip()

    def exe(self, name):
        return os.path.join(self.bin, name)

    def _spawn(self, cmd, log, append=False, env=None):
        e = None
        if env:
            e = dict(os.environ)
            e.update(env)
        p = subprocess.Popen(cmd, stdout=open(log, "a" if append else "w"), stderr=subprocess.STDOUT,
                             cwd=self.dir, env=e)
        PROCS.append(p)
        return p

    def start_worker(self, name, threads=1, delay_ms=0, cache=None, prefix=(), addr=None):
        log = os.path.join(self.dir, name + ".log")
        cmd = list(prefix) + [
               self.exe("tessera-worker"), "--coordinator", addr or self.addr, "--threads", str(threads),
               "--cache", cache or os.path.join(self.dir, "cache-" + name), "--name", name,
               "--poll-ms", "1000", "--log-level", "debug"]
        if delay_ms:
            cmd += ["--debug-unit-delay-ms", str(delay_ms)]
        p = self._spawn(cmd + self.worker_args, log, env=self.worker_env)
        self.workers[name] = (p, log)
        return p

    def tessera(self, *args, check_rc=None, timeout=120):
        cmd = [self.exe("tessera")] + [str(a) for a in args]
        if args and args[0] not in ("render", "diff"):
            cmd += ["--coordinator", self.addr] + self.client_args
        env = dict(os.environ)
        env.update(self.client_env)
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=self.dir,
                           env=env)
        if check_rc is not None and r.returncode != check_rc:
            raise Failure("`%s` exited %d (expected %d)\nstdout: %s\nstderr: %s" %
                          (" ".join(cmd), r.returncode, check_rc, r.stdout, r.stderr))
        return r

    def submit(self, scene, *args, wait=False):
        extra = list(args) + (["--wait"] if wait else [])
        r = self.tessera("submit", scene, *extra, check_rc=0)
        return r.stdout.strip().splitlines()[0], r

    def job(self, job_id):
        return json.loads(self.tessera("status", job_id, "--json", check_rc=0).stdout)

    def workers_info(self):
        return {w["name"]: w for w in json.loads(self.tessera("workers", "--json",
                                                              check_rc=0).stdout)["workers"]}

    def wait_state(self, job_id, states, timeout=120):
        return wait_until(lambda: (lambda j: j if j["state"] in states else None)(self.job(job_id)),
                          timeout, "job %s to reach %s" % (job_id, states))

    def stop_worker(self, name):
        p, _ = self.workers[name]
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                rc = p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                raise Failure("worker %s did not exit within 15 s of SIGTERM" % name)
            check(rc == 0, "worker %s exited %d after SIGTERM" % (name, rc))

    def stop(self):
        for name in list(self.workers):
            self.stop_worker(name)
        if self.coord.poll() is None:
            self.coord.send_signal(signal.SIGTERM)
            try:
                rc = self.coord.wait(timeout=15)
            except subprocess.TimeoutExpired:
                raise Failure("the coordinator did not exit within 15 s of SIGTERM")
            check(rc == 0, "the coordinator exited %d after SIGTERM" % rc)

    def dump_logs(self):
        for log in [self.coord_log] + [l for _, l in self.workers.values()]:
            try:
                lines = open(log).read().splitlines()
            except OSError:
                continue
            print("---- %s (last 40 lines)" % log)
            print("\n".join(lines[-40:]))

    def path(self, *p):
        return os.path.join(self.dir, *p)


SMALL = None  # the small test scene


def local_render(farm, out, spp, seed, *extra):
    farm.tessera("render", SMALL, "-o", out, "--spp", spp, "--seed", seed, "--threads", 2,
                 *extra, check_rc=0)


def same_image(farm, a, b):
    r = subprocess.run([farm.exe("tessera-compare-exr"), a, b], capture_output=True, text=True)
    check(r.returncode == 0, "images %s and %s differ: %s%s" % (a, b, r.stdout, r.stderr))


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
    # One worker leases one unit at a time (it sends a result while it renders the next
    # unit, so the high job's last merge may come after the low job's first lease): the order
    # of its leases is the order the coordinator chose, and every high unit goes first.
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


def case_worker_killed(f):
    # The doomed worker sleeps 3 s per unit, so it surely holds a lease when it is killed.
    f.start_worker("doomed", threads=1, delay_ms=3000)
    local_render(f, f.path("local.exr"), 4, 9)
    job, _ = f.submit(SMALL, "--spp", 4, "--seed", 9, "--pass-spp", 2)
    wait_until(lambda: f.workers_info().get("doomed", {}).get("leases", 0) > 0, 30,
               "the doomed worker to hold a lease")
    f.workers["doomed"][0].kill()  # SIGKILL
    f.workers["doomed"][0].wait()
    f.start_worker("healthy", threads=2)
    f.wait_state(job, ["done"], timeout=60)
    f.tessera("fetch", job, "-o", f.path("farm.exr"), check_rc=0)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    log = open(f.coord_log).read()
    check("event=lease-expired" in log, "the killed worker's lease was not expired")
    del f.workers["doomed"]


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
    f.start_worker("w1")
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


# ---- security: tokens per role, TLS, no open port without tokens ---------------

CLIENT_TOKEN = "c" * 8 + "-client-token-0123456789abcdef"
WORKER_TOKEN = "w" * 8 + "-worker-token-0123456789abcdef"


def write(path, text):
    with open(path, "w") as f:
        f.write(text)
    return path


def with_tokens(f):
    f.coord_args += ["--client-token-file", write(f.path("client.tokens"),
                                                  "# clients\n" + CLIENT_TOKEN + "\n"),
                     "--worker-token-file", write(f.path("worker.tokens"), WORKER_TOKEN + "\n")]
    f.client_env = {"TESSERA_CLIENT_TOKEN": CLIENT_TOKEN}
    f.worker_env = {"TESSERA_WORKER_TOKEN": WORKER_TOKEN}


def case_tokens(f):
    with_tokens(f)
    f.start_coordinator("127.0.0.1:0")
    f.start_worker("w1", threads=2)
    local_render(f, f.path("local.exr"), 4, 3)
    job, _ = f.submit(SMALL, "--spp", 4, "--seed", 3, "-o", f.path("farm.exr"), wait=True)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    # No token, a wrong token, and the worker's token are all refused for client calls, each
    # with a message that says which.
    for env, want in [({"TESSERA_CLIENT_TOKEN": ""}, "token is required"),
                      ({"TESSERA_CLIENT_TOKEN": "x" * 32}, "not valid"),
                      ({"TESSERA_CLIENT_TOKEN": WORKER_TOKEN}, "worker token cannot make client")]:
        f.client_env = env
        for cmd in (["jobs"], ["status", job], ["cancel", job]):
            r = f.tessera(*cmd)
            check(r.returncode == 1 and want in r.stderr,
                  "`tessera %s` with %s: rc %d, %s" % (" ".join(cmd), env, r.returncode, r.stderr))
    f.client_env = {"TESSERA_CLIENT_TOKEN": CLIENT_TOKEN}
    check(f.job(job)["state"] == "done", "a refused cancel changed the job")
    # A token file works as well as the environment.
    f.client_env = {"TESSERA_CLIENT_TOKEN": ""}
    f.client_args = ["--token-file", f.path("client.tokens")]
    f.tessera("jobs", check_rc=0)
    # A worker holding the client's token cannot lease work: it stops with exit code 3.
    f.worker_env = {"TESSERA_WORKER_TOKEN": CLIENT_TOKEN}
    p = f.start_worker("intruder")
    rc = p.wait(timeout=20)
    log = open(f.workers["intruder"][1]).read()
    check(rc == 3 and "client token cannot make worker calls" in log,
          "a worker with a client token: rc %s, log %s" % (rc, log[-400:]))
    del f.workers["intruder"]


def case_open_port_needs_tokens(f):
    # Listening beyond loopback without tokens is refused before any port opens.
    r = subprocess.run([f.exe("tessera-coordinator"), "--listen", "0.0.0.0:0", "--state",
                        f.path("state")], capture_output=True, text=True, timeout=30,
                       env={k: v for k, v in os.environ.items()
                            if not k.startswith("TESSERA_")})
    check(r.returncode != 0 and "configure tokens" in (r.stdout + r.stderr),
          "0.0.0.0 without tokens: rc %d, %s%s" % (r.returncode, r.stdout, r.stderr))
    # A name is loopback only if its addresses are: one that starts with "127." but resolves
    # elsewhere (or nowhere) is refused too.
    r = subprocess.run([f.exe("tessera-coordinator"), "--listen", "127.farm.test.invalid:0",
                        "--state", f.path("state")], capture_output=True, text=True, timeout=30,
                       env={k: v for k, v in os.environ.items()
                            if not k.startswith("TESSERA_")})
    check(r.returncode != 0 and "configure tokens" in (r.stdout + r.stderr),
          "127.farm.test.invalid without tokens: rc %d, %s%s" % (r.returncode, r.stdout, r.stderr))
    # A weak token is refused with the file and line.
    r = subprocess.run([f.exe("tessera-coordinator"), "--listen", "127.0.0.1:0", "--state",
                        f.path("state"), "--client-token-file",
                        write(f.path("weak.tokens"), "# c\nshort\n")],
                       capture_output=True, text=True, timeout=30)
    check(r.returncode != 0 and "weak.tokens:2" in (r.stdout + r.stderr),
          "weak token: rc %d, %s%s" % (r.returncode, r.stdout, r.stderr))


def openssl(*args, cwd):
    r = subprocess.run(["openssl"] + list(args), capture_output=True, text=True, cwd=cwd)
    check(r.returncode == 0, "openssl %s: %s" % (" ".join(args), r.stderr))


def make_certificates(d):
    """A test CA, a server certificate for 127.0.0.1/localhost and a client certificate."""
    os.makedirs(d, exist_ok=True)
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out",
            "ca.pem", "-days", "2", "-subj", "/CN=tessera test CA", cwd=d)
    write(os.path.join(d, "server.ext"),
          "subjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth\n")
    write(os.path.join(d, "client.ext"), "extendedKeyUsage=clientAuth\n")
    for who in ("server", "client"):
        openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", who + ".key", "-out",
                who + ".csr", "-subj", "/CN=tessera " + who, cwd=d)
        openssl("x509", "-req", "-in", who + ".csr", "-CA", "ca.pem", "-CAkey", "ca.key",
                "-CAcreateserial", "-out", who + ".pem", "-days", "2", "-extfile", who + ".ext",
                cwd=d)
    return lambda n: os.path.join(d, n)


def case_tls(f):
    if shutil.which("openssl") is None:
        raise Failure("the openssl command is missing (scripts/setup.sh installs it)")
    c = make_certificates(f.path("pki"))
    with_tokens(f)
    f.coord_args += ["--tls-cert", c("server.pem"), "--tls-key", c("server.key"),
                     "--tls-client-ca", c("ca.pem")]
    f.start_coordinator("127.0.0.1:0")
    mtls = ["--tls-ca", c("ca.pem"), "--tls-cert", c("client.pem"), "--tls-key", c("client.key")]
    f.worker_args = mtls
    f.client_args = mtls
    f.start_worker("w1", threads=2)
    local_render(f, f.path("local.exr"), 4, 5)
    f.submit(SMALL, "--spp", 4, "--seed", 5, "-o", f.path("farm.exr"), wait=True)
    same_image(f, f.path("farm.exr"), f.path("local.exr"))
    # Without a client certificate, or in plaintext, the coordinator cannot be reached at all.
    for args in (["--tls-ca", c("ca.pem")], []):
        f.client_args = args
        r = f.tessera("jobs", timeout=60)
        check(r.returncode == 3, "`tessera jobs %s` against mutual TLS: rc %d, %s" %
              (" ".join(args), r.returncode, r.stderr))
    # A CA that did not sign the server's certificate is refused too.
    other = make_certificates(f.path("other-pki"))
    f.client_args = ["--tls-ca", other("ca.pem"), "--tls-cert", c("client.pem"), "--tls-key",
                     c("client.key")]
    check(f.tessera("jobs", timeout=60).returncode == 3, "a foreign CA was trusted")
    f.client_args = mtls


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
    f.coord_args += ["--checkpoint-seconds", "1"]
    f.coord.send_signal(signal.SIGTERM)
    f.coord.wait(timeout=15)
    f.start_coordinator(f.addr)
    f.start_worker("w1", threads=1, delay_ms=80)
    f.start_worker("w2", threads=1, delay_ms=80)
    local_render(f, f.path("local.exr"), 16, 23, "--tile", 16, "--pass-spp", 2)
    job, _ = f.submit(SMALL, "--spp", 16, "--seed", 23, "--tile", 16, "--pass-spp", 2)
    total = f.job(job)["units_total"]
    # Past the first checkpoint (1 s) and well into the job.
    wait_until(lambda: f.job(job)["units_done"] >= total // 2, 60, "half of the units")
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
    replayed = log_units(second, job, "replayed")
    resumed = [l for l in lines[before:] if "event=resumed" in l and job in l]
    check(resumed, "the second coordinator did not resume the job")
    from_checkpoint = int(re.search(r"from_checkpoint=(\d+)", resumed[0]).group(1))
    check(len(set(merged2)) == len(merged2), "a unit was merged twice after the restart")
    check(not set(merged2) & (set(merged1) | set(replayed)),
          "units merged before the crash were merged again: %s" %
          sorted(set(merged2) & (set(merged1) | set(replayed))))
    check(from_checkpoint + len(replayed) + len(merged2) == total,
          "checkpoint %d + replayed %d + merged after %d != %d units" %
          (from_checkpoint, len(replayed), len(merged2), total))
    check(from_checkpoint > 0, "no checkpoint was taken before the crash")
    # Renders: every unit once, plus at most the one each worker held at the crash.
    renders = sum(len(log_units(l, job, "leased")) for _, l in f.workers.values())
    check(renders <= total + len(f.workers),
          "%d renders for %d units with %d workers" % (renders, total, len(f.workers)))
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


class Skip(Exception):
    pass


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


NO_START = {"tokens", "open_port_needs_tokens", "tls", "network_cut"}
# Cases of other driver scripts that reuse this one's farm and main (name -> function).
EXTRA_CASES = {}


def main():
    global ARGS, SMALL
    ap = argparse.ArgumentParser()
    ap.add_argument("--list", action="store_true",
                    help="print the case names, one a line (ctest makes one test of each)")
    ap.add_argument("--bin")
    ap.add_argument("--scenes")
    ap.add_argument("--work")
    ap.add_argument("--case")
    ARGS = ap.parse_args()
    if ARGS.list:
        print("\n".join(n[len("case_"):] for n in globals() if n.startswith("case_")))
        return 0
    if not (ARGS.bin and ARGS.scenes and ARGS.work and ARGS.case):
        ap.error("--bin, --scenes, --work and --case are required")
    SMALL = os.path.join(ARGS.scenes, "small", "small.xml")
    fn = EXTRA_CASES.get(ARGS.case) or globals().get("case_" + ARGS.case)
    if not fn:
        print("unknown case", ARGS.case)
        return 2
    ttl = {"worker_killed": 1000, "late_duplicate": 800}.get(ARGS.case, 3000)
    farm = Farm(ARGS.case, ttl_ms=ttl, start=ARGS.case not in NO_START)
    t0 = time.time()
    try:
        fn(farm)
        if hasattr(farm, "coord"):
            farm.stop()
    except Skip as e:
        print("SKIP:", e)
        return 77
    except Failure as e:
        print("FAIL:", e)
        farm.dump_logs()
        return 1
    finally:
        kill_all()
    print("PASS %s (%.1f s)" % (ARGS.case, time.time() - t0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
