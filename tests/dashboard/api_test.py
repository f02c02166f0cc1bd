#!/usr/bin/env python3
"""The dashboard's JSON API and /metrics against a running coordinator and worker on
loopback (label `integration`). Python standard library only.

Checks, while a slowed-down job runs: the job list and job record agree with the gRPC side
(`tessera status --json`), the image changes and its spp header grows as passes land, the
tile statistics and the convergence series follow the passes, the workers table, metrics
counters moving, re-prioritising, cancelling another job; after the job ends: the preview at
exposure 0 is the coordinator's final PNG byte for byte, and exposure changes it.
Case `auth`: with tokens and TLS, the page is public, /api/ needs the client token over
HTTPS, and --http-listen beyond loopback without tokens is refused.
"""
import argparse
import http.client
import json
import os
import shutil
import subprocess
import sys
import urllib.error
import urllib.request

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
import farm_harness  # noqa: E402
from farm_harness import Failure, HttpError, check, wait_until  # noqa: E402


def expect_http_error(code, fn, what):
    try:
        fn()
    except HttpError as e:
        check(e.code == code, "%s: HTTP %d (expected %d): %s" % (what, e.code, code, e.body))
        check("error" in json.loads(e.body), "%s: the error body has no 'error'" % what)
        return
    raise Failure("%s: no error (expected HTTP %d)" % (what, code))


def run(f, scene):
    f.start_worker("w1", threads=1, delay_ms=40)
    # 4 tiles x 32 passes, each unit slowed to >= 40 ms: at least 5 s of running, more than
    # the checks below need before they cancel it (it never runs to the end).
    job = f.submit(scene, "--spp", 64, "--pass-spp", 2, "--seed", 3)[0]
    other = f.submit(scene, "--spp", 8, "--priority", -5, "--name", "second")[0]

    jobs = f.get_json("/api/jobs")["jobs"]
    check([j["id"] for j in jobs] == [job, other], "job list %s" % [j["id"] for j in jobs])
    check(jobs[1]["name"] == "second" and jobs[1]["priority"] == -5, "second job %s" % jobs[1])
    # No estimate yet, and why it cannot be trusted.
    check(jobs[1]["error_estimate"] is None and jobs[1]["estimate_reliable"] is False
          and "too few" in jobs[1]["estimate_note"], "queued job's estimate %s" % jobs[1])

    # Two images at different points of the run: both PNGs, different, later has more spp.
    wait_until(lambda: f.api_job(job)["passes_done"] >= 2, 60, "two passes of %s" % job)
    _, h1, img1 = f.request("GET", "/api/jobs/%s/image.png" % job)
    check(h1["Content-Type"] == "image/png" and img1[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG")
    spp1 = int(h1["X-Tessera-Spp"])
    m1 = f.metrics()
    wait_until(lambda: f.api_job(job)["spp_reached"] >= spp1 + 4, 60, "more passes of %s" % job)
    _, h2, img2 = f.request("GET", "/api/jobs/%s/image.png" % job)
    check(int(h2["X-Tessera-Spp"]) > spp1, "spp header did not grow: %s -> %s" %
          (spp1, h2["X-Tessera-Spp"]))
    check(img1 != img2, "the image did not change while the job ran")

    j = f.api_job(job)
    check(j["state"] == "running", "job is %s, expected running (too fast?)" % j["state"])
    grpc = f.job(job)
    for k in ("units_total", "tiles", "passes", "width", "height", "spp"):
        check(j[k] == grpc[k], "%s: HTTP %s, gRPC %s" % (k, j[k], grpc[k]))
    check(j["units_done"] <= grpc["units_done"], "HTTP saw more units than the later gRPC call")
    check(0 < j["progress"] < 1, "progress %s" % j["progress"])
    check(j["error_estimate"] is not None and j["error_estimate"] > 0,
          "no error estimate after 2 passes: %s" % j["error_estimate"])
    # Never without whether it can be trusted: a note exactly when it cannot.
    check(isinstance(j["estimate_reliable"], bool)
          and (j["estimate_note"] is None) == j["estimate_reliable"], "reliability of %s" % j)
    pts = f.get_json("/api/jobs/%s/convergence" % job)["points"]
    check(pts and all(p["estimate_reliable"] in (True, False) for p in pts),
          "convergence points without their reliability: %s" % pts)
    check(j["units_per_second"] > 0 and j["eta_seconds"] is not None and j["eta_seconds"] > 0,
          "rate/ETA %s %s" % (j["units_per_second"], j["eta_seconds"]))

    tiles = f.get_json("/api/jobs/%s/tiles" % job)["tiles"]
    check(len(tiles) == j["tiles"] == 4, "%d tiles" % len(tiles))
    check(sum((t["x1"] - t["x0"]) * (t["y1"] - t["y0"]) for t in tiles) == j["width"] * j["height"],
          "tiles do not cover the image")
    check(all(t["spp"] >= j["spp_reached"] and t["passes"] >= j["passes_done"] for t in tiles),
          "a tile is behind the job's completed passes: %s" % tiles)
    check(all(t["rel_mse"] is not None and t["rel_mse"] >= 0 for t in tiles), "tile errors %s" % tiles)

    pts = f.get_json("/api/jobs/%s/convergence" % job)["points"]
    check(len(pts) >= 2, "convergence series %s" % pts)
    check(all(a["seconds"] <= b["seconds"] and a["spp"] < b["spp"] for a, b in zip(pts, pts[1:])),
          "convergence series out of order: %s" % pts)

    workers = f.get_json("/api/workers")["workers"]
    check(len(workers) == 1 and workers[0]["name"] == "w1" and workers[0]["threads"] == 1 and
          workers[0]["state"] in ("busy", "idle") and workers[0]["units_done"] > 0 and
          workers[0]["blocklisted_jobs"] == [], "workers %s" % workers)

    m2 = f.metrics()
    check(m2["tessera_merges_total"] > m1["tessera_merges_total"], "merges_total did not move")
    check(m2["tessera_jobs{state=\"running\"}"] == 1 and m2["tessera_jobs{state=\"queued\"}"] == 1,
          "jobs by state %s" % {k: v for k, v in m2.items() if k.startswith("tessera_jobs")})
    check(m2["tessera_workers_online"] == 1, "workers online %s" % m2["tessera_workers_online"])
    check(m2["tessera_units{state=\"done\"}"] >= j["units_done"], "units done metric")

    # Re-prioritise the queued job; the gRPC side sees it.
    r = f.post_json("/api/jobs/%s/priority" % other, {"priority": 7})
    check(r["priority"] == 7, "priority reply %s" % r)
    check(f.job(other)["priority"] == 7,
          "the gRPC side does not see the new priority")
    # Its units now go first: it finishes while the first job is still running.
    wait_until(lambda: f.api_job(other)["state"] == "done", 60, "the re-prioritised job")
    check(f.api_job(job)["state"] == "running", "the first job finished before the raised one")

    # Errors are JSON with the right code.
    expect_http_error(404, lambda: f.get_json("/api/jobs/no-such-job"), "unknown job")
    expect_http_error(400, lambda: f.request("GET", "/api/jobs/%s/image.png?exposure=x" % job),
                      "bad exposure")
    expect_http_error(400, lambda: f.post_json("/api/jobs/%s/priority" % job, {"p": 1}),
                      "priority without a number")
    expect_http_error(415, lambda: f.request("POST", "/api/jobs/%s/cancel" % job, b"x",
                                             content_type="text/plain"), "non-JSON POST")
    expect_http_error(409, lambda: f.post_json("/api/jobs/%s/priority" % other, {"priority": 1}),
                      "priority of a finished job")

    # The finished job's preview is the final PNG; exposure changes it.
    final_png = open(f.path("state", "results", other + ".png"), "rb").read()
    check(f.request("GET", "/api/jobs/%s/image.png?exposure=0" % other)[2] == final_png,
          "preview at exposure 0 differs from the final PNG")
    check(f.request("GET", "/api/jobs/%s/image.png?exposure=2" % other)[2] != final_png,
          "exposure +2 did not change the image")

    # Cancel over HTTP; the gRPC side agrees and the worker stops getting its units.
    r = f.post_json("/api/jobs/%s/cancel" % job, {})
    check(r["state"] == "cancelled", "cancel reply %s" % r)
    check(f.job(job)["state"] == "cancelled",
          "the gRPC side does not see the cancel")
    wait_until(lambda: f.metrics()["tessera_leases_active"] == 0, 20, "leases to drain")
    m3 = f.metrics()
    check(m3["tessera_jobs{state=\"cancelled\"}"] == 1 and m3["tessera_jobs{state=\"done\"}"] == 1,
          "jobs by state after cancel")
    check(m3["tessera_units{state=\"pending\"}"] == 0, "a cancelled job still has pending units")
    j = f.api_job(job)

    # Operator routes: the unit list, the EXR, retry and delete, worker modes.
    units = f.get_json("/api/jobs/%s/units?limit=2" % job)
    check(units["total"] == j["units_total"] and [u["unit"] for u in units["units"]] == [0, 1] and
          units["units"][0]["state"] == "done" and units["units"][0]["worker"] == "w1",
          "units %s" % units)
    expect_http_error(400, lambda: f.get_json("/api/jobs/%s/units?limit=-1" % job), "bad limit")
    status, h, exr = f.request("GET", "/api/jobs/%s/image.exr" % job)
    check(exr[:4] == b"\x76\x2f\x31\x01" and "partial" in h["Content-Disposition"],
          "image.exr of a cancelled job: %s" % h)
    r = f.post_json("/api/jobs/%s/retry" % job, {})
    check(r["state"] == "queued" and r["units_done"] == 0, "retry %s" % r)
    expect_http_error(409, lambda: f.post_json("/api/jobs/%s/retry" % job, {}), "retry twice")
    r = f.post_json("/api/jobs/%s/delete" % job, {})
    check(r["deleted"] and r["state"] in ("queued", "running"), "delete %s" % r)
    expect_http_error(404, lambda: f.api_job(job), "a deleted job")
    wid = workers[0]["id"]
    r = f.post_json("/api/workers/%s/mode" % wid, {"mode": "drain"})
    check(r["workers"][0]["mode"] == "drain" and r["workers"][0]["state"] in ("draining", "drained"),
          "drain %s" % r)
    f.post_json("/api/workers/%s/mode" % wid, {"mode": "active"})
    expect_http_error(400, lambda: f.post_json("/api/workers/%s/mode" % wid, {"mode": "x"}),
                      "a bad mode")
    check(f.post_json("/api/workers/%s/clear-blocklist" % wid, {})["jobs"] == [], "blocklist")
    expect_http_error(404, lambda: f.post_json("/api/workers/nobody/mode", {"mode": "drain"}),
                      "an unknown worker")

    # A target-error job: its target is reported, and once done its progress is whole and
    # its tiles' sample counts match the job's range.
    adaptive = f.submit(scene, "--target-error", "0.004", "--max-spp", 64, "--pass-spp", 2,
                        "--seed", 5)[0]
    wait_until(lambda: f.api_job(adaptive)["state"] == "done", 120, "the target-error job")
    a = f.api_job(adaptive)
    check(a["target_error"] == 0.004 and a["progress"] == 1 and a["eta_seconds"] == 0,
          "target-error job record %s" % a)
    check(a["error_estimate"] is not None and a["spp_max_reached"] >= a["spp_reached"], str(a))
    check((a["estimate_note"] is None) == a["estimate_reliable"], "reliability of %s" % a)
    spps = [t["spp"] for t in f.get_json("/api/jobs/%s/tiles" % adaptive)["tiles"]]
    check(min(spps) == a["spp_reached"] and max(spps) == a["spp_max_reached"],
          "tile spp %s against the job's %s..%s" % (spps, a["spp_reached"], a["spp_max_reached"]))

    # The page and its files.
    status, headers, body = f.request("GET", "/")
    check(headers["Content-Type"].startswith("text/html") and b"app.js" in body, "index page")
    for path, mime in (("/app.js", "text/javascript"), ("/style.css", "text/css")):
        check(f.request("GET", path)[1]["Content-Type"].startswith(mime), path)
    # The page shows the estimate with its reliability.
    check(b"estimate_reliable" in f.request("GET", "/app.js")[2], "app.js ignores the reliability")


CLIENT_TOKEN = "c" * 8 + "-client-token-0123456789abcdef"
WORKER_TOKEN = "w" * 8 + "-worker-token-0123456789abcdef"


def openssl(*args, cwd):
    r = subprocess.run(["openssl"] + list(args), capture_output=True, text=True, cwd=cwd)
    check(r.returncode == 0, "openssl %s: %s" % (" ".join(args), r.stderr))


def run_auth(args, scene):
    """Tokens and TLS on: the page is public, /api/ needs the client token, over HTTPS."""
    if shutil.which("openssl") is None:
        raise Failure("the openssl command is missing (scripts/setup.sh installs it)")
    d = os.path.join(args.work, "pki")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    open(os.path.join(d, "server.ext"), "w").write("subjectAltName=IP:127.0.0.1\n")
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem",
            "-days", "2", "-subj", "/CN=tessera dashboard test CA", cwd=d)
    openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "server.key", "-out", "server.csr",
            "-subj", "/CN=tessera dashboard test", cwd=d)
    openssl("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
            "-CAcreateserial", "-out", "server.pem", "-days", "2", "-extfile", "server.ext", cwd=d)
    tokens = os.path.join(args.work, "tokens")
    os.makedirs(tokens, exist_ok=True)
    for who, tok in (("client", CLIENT_TOKEN), ("worker", WORKER_TOKEN)):
        open(os.path.join(tokens, who), "w").write(tok + "\n")
    farm_harness.ARGS = args
    f = farm_harness.Farm("auth", https_ca=os.path.join(d, "ca.pem"), start=False)
    f.coord_args = ["--client-token-file", os.path.join(tokens, "client"),
                    "--worker-token-file", os.path.join(tokens, "worker"),
                    "--tls-cert", os.path.join(d, "server.pem"),
                    "--tls-key", os.path.join(d, "server.key")]
    f.client_env = {"TESSERA_CLIENT_TOKEN": CLIENT_TOKEN,
                    "TESSERA_TLS_CA": os.path.join(d, "ca.pem")}
    f.start_coordinator("127.0.0.1:0")
    try:
        check(f.http.startswith("https://"), f.http)
        job = f.submit(scene, "--spp", 2, "--tls-ca", os.path.join(d, "ca.pem"))[0]
        check(f.request("GET", "/")[0] == 200, "the page itself should be public")
        check("tessera_jobs" in f.request("GET", "/metrics")[2].decode(), "/metrics")
        expect_http_error(401, lambda: f.get_json("/api/jobs"), "no token")
        for bad, code in ((WORKER_TOKEN, 403), ("x" * 40, 401)):
            f.headers = {"Authorization": "Bearer " + bad}
            expect_http_error(code, lambda: f.get_json("/api/jobs"), "token %s..." % bad[:4])
            expect_http_error(code, lambda: f.post_json("/api/jobs/%s/cancel" % job, {}),
                              "cancel with token %s..." % bad[:4])
        f.headers = {"Authorization": "Bearer " + CLIENT_TOKEN}
        check([j["id"] for j in f.get_json("/api/jobs")["jobs"]] == [job], "job list with token")
        check(f.post_json("/api/jobs/%s/cancel" % job, {})["state"] == "cancelled", "cancel")
        # Plain HTTP on the HTTPS port gets no answer.
        plain = f.http.replace("https://", "http://") + "/api/jobs"
        try:
            urllib.request.urlopen(plain, timeout=10).read()
            raise Failure("plain HTTP was answered on the HTTPS port")
        except (urllib.error.URLError, ConnectionError, http.client.HTTPException):
            pass
    finally:
        f.stop()
    # Beyond loopback without tokens the coordinator refuses to start.
    r = subprocess.run([os.path.join(args.bin, "tessera-coordinator"), "--listen", "127.0.0.1:0",
                        "--http-listen", "0.0.0.0:0", "--state", os.path.join(args.work, "open")],
                       capture_output=True, text=True, timeout=30)
    check(r.returncode != 0 and "configure tokens" in r.stdout + r.stderr,
          "--http-listen 0.0.0.0 without tokens: rc %d, %s%s" % (r.returncode, r.stdout, r.stderr))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--scene", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--case", choices=["api", "auth"], default="api")
    args = ap.parse_args()
    if args.case == "auth":
        try:
            run_auth(args, os.path.abspath(args.scene))
        except (Failure, HttpError) as e:
            print("FAIL:", e)
            return 1
        print("PASS")
        return 0
    farm_harness.ARGS = args
    f = farm_harness.Farm("api", http=True)
    ok = False
    try:
        run(f, os.path.abspath(args.scene))
        ok = True
    except (Failure, HttpError) as e:
        print("FAIL:", e)
        f.dump_logs()
    finally:
        try:
            f.stop()
        except Failure as e:
            print("FAIL:", e)
            ok = False
    print("PASS" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
