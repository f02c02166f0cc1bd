#!/usr/bin/env python3
"""Security of the farm (label `integration`): tokens per role (clients and workers, from
the environment or a file, each refusal saying why), no port beyond loopback without tokens,
weak tokens refused with file and line, and mutual TLS (a test CA made with openssl).
Cases start their coordinator themselves (farm_harness.Farm). Python standard library only.
"""
import os
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from farm_harness import (CLIENT_TOKEN, WORKER_TOKEN, Failure, check,  # noqa: E402
                          local_render, run_cases, same_image, with_tokens, write)

ARGS = SMALL = None  # set by run_cases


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


if __name__ == "__main__":
    sys.exit(run_cases(globals(), no_start={"tokens", "open_port_needs_tokens", "tls"}))
