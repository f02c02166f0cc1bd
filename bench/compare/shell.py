"""Paths and subprocess helpers of the compare package."""
import hashlib
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tools", "python"))


def log(msg):
    print(msg, flush=True)


def run(cmd, env=None):
    """Runs `cmd` (any items, made strings), returns its stdout; exits naming it on failure."""
    cmd = [str(c) for c in cmd]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        sys.exit("compare: %s failed (%d):\n%s%s" % (" ".join(cmd), r.returncode,
                                                    r.stdout or "", r.stderr or ""))
    return r.stdout


def digest(paths):
    """Short content hash of files (a path that does not exist counts by its name)."""
    h = hashlib.sha256()
    for p in paths:
        h.update(open(p, "rb").read() if os.path.exists(p) else p.encode())
    return h.hexdigest()[:16]


def med(xs):
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}
