"""What every process-driving test script shares: the processes it started (all killed at
exit, also on failure or SIGTERM), a failure type, and polling with a deadline.
Python standard library only. Import it as `import procs` after putting tests/integration on
sys.path; append every Popen to procs.PROCS.
"""
import atexit
import signal
import sys
import time

PROCS = []


def kill_all():
    for p in PROCS:
        if p.poll() is None:
            try:
                p.kill()
            except OSError:
                pass
    for p in PROCS:
        try:
            p.wait(timeout=5)
        except Exception:
            pass


atexit.register(kill_all)
signal.signal(signal.SIGTERM, lambda *a: sys.exit(1))


class Failure(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Failure(msg)


def wait_until(pred, timeout, what, period=0.05):
    end = time.time() + timeout
    while time.time() < end:
        v = pred()
        if v:
            return v
        time.sleep(period)
    raise Failure("timed out waiting for " + what)
