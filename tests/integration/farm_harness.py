"""The farm driver that the process-level tests and benches share (Python standard library
only): `Farm` starts a coordinator (port 0, the bound port read from --port-file) and workers
as separate processes on 127.0.0.1 and drives them with the `tessera` client; every process
it starts is stopped at exit, also when a case fails (procs.py). With http=True the
coordinator also serves its dashboard (port 0 too), which request/get_json/post_json/api_job/
metrics speak to (HTTPS when https_ca names the CA to trust). `run_cases` is the command
line of a script of `case_NAME(farm)` functions: `--list` prints the names (CMake makes one
ctest of each), `--case NAME` runs one. Images are compared with tessera-compare-exr: 1e-5
relative per pixel and channel.

Set ARGS (an object with .bin and .work) before making a Farm outside run_cases.
"""
import argparse
import json
import os
import shutil
import signal
import ssl
import subprocess
import sys
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from procs import PROCS, Failure, check, kill_all, wait_until  # noqa: E402,F401

ARGS = None
SMALL = None  # the small test scene (set by run_cases)


class Skip(Exception):
    """A case that cannot run on this machine (ctest reports it skipped, exit code 77)."""


class HttpError(Exception):
    def __init__(self, code, body):
        super().__init__("HTTP %d: %s" % (code, body))
        self.code, self.body = code, body


class Farm:
    def __init__(self, name, ttl_ms=3000, max_attempts=3, start=True, http=False, https_ca=None):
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
        # The dashboard: HTTP headers sent with every request (a token), and the one CA
        # trusted for HTTPS.
        self.serve_http, self.headers = http or bool(https_ca), {}
        self.https = https_ca is not None
        self.ssl = ssl.create_default_context(cafile=https_ca) if https_ca else None
        if start:
            self.start_coordinator("127.0.0.1:0")

    def start_coordinator(self, listen):
        port_file, http_file = os.path.join(self.dir, "port"), os.path.join(self.dir, "http-port")
        files = [port_file] + ([http_file] if self.serve_http else [])
        for f in files:
            if os.path.exists(f):
                os.remove(f)
        http_args = ["--http-listen", "127.0.0.1:0", "--http-port-file", http_file] \
            if self.serve_http else []
        self.coord = self._spawn(
            [self.exe("tessera-coordinator"), "--listen", listen, "--state",
             os.path.join(self.dir, "state"), "--port-file", port_file, "--lease-ttl-ms",
             str(self.ttl_ms), "--max-attempts", str(self.max_attempts), "--log-level", "debug"]
            + http_args + self.coord_args,
            self.coord_log, append=True)
        wait_until(lambda: all(os.path.exists(f) for f in files) or self.coord.poll() is not None,
                   20, "the coordinator's ports")
        check(self.coord.poll() is None, "the coordinator exited at start")
        self.addr = "127.0.0.1:" + open(port_file).read().strip()
        if self.serve_http:
            self.http = ("https" if self.https else "http") + "://127.0.0.1:" + \
                open(http_file).read().strip()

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

    # ---- the dashboard's HTTP API (http=True) ----
    def request(self, method, path, body=None, content_type="application/json", headers=None):
        data = None if body is None else (body if isinstance(body, bytes) else
                                          json.dumps(body).encode())
        req = urllib.request.Request(self.http + path, data=data, method=method)
        if data is not None and content_type:
            req.add_header("Content-Type", content_type)
        for k, v in dict(self.headers, **(headers or {})).items():
            req.add_header(k, v)
        try:
            with urllib.request.urlopen(req, timeout=30, context=self.ssl) as r:
                return r.status, dict(r.headers), r.read()
        except urllib.error.HTTPError as e:
            raise HttpError(e.code, e.read().decode(errors="replace"))

    def get_json(self, path):
        status, headers, body = self.request("GET", path)
        check(headers.get("Content-Type") == "application/json",
              "%s answered %s, not JSON" % (path, headers.get("Content-Type")))
        return json.loads(body)

    def post_json(self, path, body):
        return json.loads(self.request("POST", path, body)[2])

    def api_job(self, job_id):
        """The job as the dashboard reads it (job() is what `tessera status` says)."""
        return self.get_json("/api/jobs/" + job_id)

    def metrics(self):
        out = {}
        for line in self.request("GET", "/metrics")[2].decode().splitlines():
            if line and not line.startswith("#"):
                name, value = line.rsplit(" ", 1)
                out[name] = float(value)
        return out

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


def local_render(farm, out, spp, seed, *extra):
    farm.tessera("render", SMALL, "-o", out, "--spp", spp, "--seed", seed, "--threads", 2,
                 *extra, check_rc=0)


def same_image(farm, a, b):
    r = subprocess.run([farm.exe("tessera-compare-exr"), a, b], capture_output=True, text=True)
    check(r.returncode == 0, "images %s and %s differ: %s%s" % (a, b, r.stdout, r.stderr))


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


def run_cases(cases, name_prefix="", ttl_ms=None, no_start=()):
    """The command line of a case script; `cases` is the script's globals(), whose
    `case_NAME(farm)` functions are the cases. Sets the script's ARGS and SMALL too. A case in
    `no_start` starts its coordinator itself; `ttl_ms` maps a case to its lease TTL."""
    global ARGS, SMALL
    ap = argparse.ArgumentParser()
    ap.add_argument("--list", action="store_true",
                    help="print the case names, one a line (ctest makes one test of each)")
    ap.add_argument("--bin")
    ap.add_argument("--scenes")
    ap.add_argument("--work")
    ap.add_argument("--case")
    ARGS = ap.parse_args()
    names = [n[len("case_"):] for n in cases if n.startswith("case_")]
    if ARGS.list:
        print("\n".join(names))
        return 0
    if not (ARGS.bin and ARGS.scenes and ARGS.work and ARGS.case):
        ap.error("--bin, --scenes, --work and --case are required")
    SMALL = os.path.join(ARGS.scenes, "small", "small.xml")
    cases["ARGS"], cases["SMALL"] = ARGS, SMALL
    if ARGS.case not in names:
        print("unknown case", ARGS.case)
        return 2
    farm = Farm(name_prefix + ARGS.case, ttl_ms=(ttl_ms or {}).get(ARGS.case, 3000),
                start=ARGS.case not in no_start)
    t0 = time.time()
    try:
        cases["case_" + ARGS.case](farm)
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
