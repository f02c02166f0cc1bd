"""A coordinator with its HTTP dashboard and workers on loopback, for the dashboard tests.

Python standard library only. Every process started is stopped by stop(), also on failure
(the drivers call it from finally, and atexit/SIGTERM catch the rest). Ports are ephemeral:
the coordinator writes the gRPC and HTTP ports it bound to files.
"""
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

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
from procs import PROCS, Failure, check, wait_until  # noqa: E402,F401
from procs import kill_all as _kill_all  # noqa: E402


class HttpError(Exception):
    def __init__(self, code, body):
        super().__init__("HTTP %d: %s" % (code, body))
        self.code, self.body = code, body


class Farm:
    def __init__(self, bin_dir, work, name, coord_args=(), https_ca=None, env=None):
        self.bin = bin_dir
        self.dir = os.path.join(work, name)
        shutil.rmtree(self.dir, ignore_errors=True)
        os.makedirs(self.dir)
        self.workers = []
        self.env = dict(os.environ, **(env or {}))
        self.headers = {}
        # HTTPS when the coordinator serves TLS: trust only the test's CA.
        self.ssl = ssl.create_default_context(cafile=https_ca) if https_ca else None
        port_file, http_file = self.path("port"), self.path("http-port")
        self.coord_log = self.path("coordinator.log")
        self.coord = self.spawn(
            [self.exe("tessera-coordinator"), "--listen", "127.0.0.1:0", "--port-file", port_file,
             "--http-listen", "127.0.0.1:0", "--http-port-file", http_file,
             "--state", self.path("state"), "--lease-ttl-ms", "3000", "--log-level", "debug"]
            + list(coord_args), self.coord_log)
        wait_until(lambda: (os.path.exists(port_file) and os.path.exists(http_file))
                   or self.coord.poll() is not None, 20, "the coordinator's ports")
        check(self.coord.poll() is None, "the coordinator exited at start")
        self.addr = "127.0.0.1:" + open(port_file).read().strip()
        self.http = ("https" if https_ca else "http") + "://127.0.0.1:" + \
            open(http_file).read().strip()

    def path(self, *p):
        return os.path.join(self.dir, *p)

    def exe(self, name):
        return os.path.join(self.bin, name)

    def spawn(self, cmd, log):
        p = subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT, cwd=self.dir,
                             env=self.env)
        PROCS.append(p)
        return p

    def start_worker(self, name, threads=1, delay_ms=0):
        cmd = [self.exe("tessera-worker"), "--coordinator", self.addr, "--threads", str(threads),
               "--cache", self.path("cache-" + name), "--name", name, "--poll-ms", "500",
               "--log-level", "debug"]
        if delay_ms:
            cmd += ["--debug-unit-delay-ms", str(delay_ms)]
        p = self.spawn(cmd, self.path(name + ".log"))
        self.workers.append((name, p))
        return p

    def tessera(self, *args, check_rc=0):
        cmd = [self.exe("tessera")] + [str(a) for a in args] + ["--coordinator", self.addr]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=self.dir,
                           env=self.env)
        if check_rc is not None and r.returncode != check_rc:
            raise Failure("`%s` exited %d\nstdout: %s\nstderr: %s" %
                          (" ".join(cmd), r.returncode, r.stdout, r.stderr))
        return r

    def submit(self, scene, *args):
        return self.tessera("submit", scene, *args).stdout.strip().splitlines()[0]

    # ---- HTTP ----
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

    def job(self, job_id):
        return self.get_json("/api/jobs/" + job_id)

    def metrics(self):
        text = self.request("GET", "/metrics")[2].decode()
        out = {}
        for line in text.splitlines():
            if line and not line.startswith("#"):
                name, value = line.rsplit(" ", 1)
                out[name] = float(value)
        return out

    def stop(self):
        errors = []
        for name, p in self.workers:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    errors.append("worker %s did not stop within 15 s" % name)
        if self.coord.poll() is None:
            self.coord.send_signal(signal.SIGTERM)
            try:
                rc = self.coord.wait(timeout=15)
                if rc != 0:
                    errors.append("the coordinator exited %d after SIGTERM" % rc)
            except subprocess.TimeoutExpired:
                errors.append("the coordinator did not stop within 15 s of SIGTERM")
        _kill_all()
        if errors:
            raise Failure("; ".join(errors))

    def dump_logs(self):
        logs = [self.coord_log] + [self.path(n + ".log") for n, _ in self.workers]
        for log in logs:
            try:
                lines = open(log).read().splitlines()
            except OSError:
                continue
            print("---- %s (last 30 lines)" % log)
            print("\n".join(lines[-30:]))
