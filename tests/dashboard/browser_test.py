#!/usr/bin/env python3
"""The dashboard in a real browser (label `integration`): headless Chromium, driven over the
DevTools protocol, against a coordinator and a slowed-down worker on loopback.

Checks: the page loads without script errors and the job list shows the job; the preview
image is replaced while the job runs (more units merged each time); the keyboard changes the
exposure (and the image reloads); the cancel button (two presses) cancels the job, which the
API and the page then show. Prints the page's load time from the Performance API and saves
screenshots as test artifacts. Run by run_browser_test.sh, which skips (77) when Chromium
or the pinned websocket-client cannot be had.
"""
import argparse
import base64
import json
import os
import shutil
import subprocess
import sys
import time
import urllib.request

import websocket  # websocket-client, pinned in requirements.txt

import dashfarm
from dashfarm import Failure, HttpError, check, wait_until


class Browser:
    """Headless Chromium and one page, spoken to over the DevTools protocol."""

    def __init__(self, exe, profile, log):
        shutil.rmtree(profile, ignore_errors=True)
        os.makedirs(profile)
        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--no-first-run", "--disable-extensions", "--remote-debugging-port=0",
             "--user-data-dir=" + profile, "--window-size=1280,1200", "about:blank"],
            stdout=open(log, "w"), stderr=subprocess.STDOUT)
        dashfarm.PROCS.append(self.proc)
        # With port 0 Chromium writes the port it took into the profile.
        port_file = os.path.join(profile, "DevToolsActivePort")
        wait_until(lambda: (os.path.exists(port_file) and open(port_file).read().strip())
                   or self.proc.poll() is not None, 60, "Chromium's DevTools port")
        check(self.proc.poll() is None, "Chromium exited at start (see %s)" % log)
        port = open(port_file).read().split()[0]
        targets = json.loads(urllib.request.urlopen(
            "http://127.0.0.1:%s/json/list" % port, timeout=10).read())
        page = [t for t in targets if t["type"] == "page"]
        check(page, "Chromium has no page target: %s" % targets)
        # No Origin header: Chromium refuses DevTools WebSockets from unlisted origins.
        self.ws = websocket.create_connection(page[0]["webSocketDebuggerUrl"], timeout=30,
                                              suppress_origin=True)
        self.next_id = 0
        self.events = []
        self.call("Page.enable")
        self.call("Runtime.enable")

    def call(self, method, **params):
        self.next_id += 1
        my = self.next_id
        self.ws.send(json.dumps({"id": my, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == my:
                if "error" in msg:
                    raise Failure("%s: %s" % (method, msg["error"]))
                return msg.get("result", {})
            if "method" in msg:
                self.events.append(msg)

    def eval(self, expr):
        r = self.call("Runtime.evaluate", expression=expr, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise Failure("page script `%s` threw: %s" % (expr, r["exceptionDetails"]))
        return r["result"].get("value")

    def wait_for(self, expr, timeout, what):
        return wait_until(lambda: self.eval(expr), timeout, what, period=0.1)

    def key(self, key, code):
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, key=key, code=code,
                      text=key if kind == "keyDown" else "")

    def screenshot(self, path):
        data = self.call("Page.captureScreenshot", format="png")["data"]
        with open(path, "wb") as f:
            f.write(base64.b64decode(data))
        print("screenshot:", path)

    def script_errors(self):
        return [e["params"]["exceptionDetails"] for e in self.events
                if e.get("method") == "Runtime.exceptionThrown"]

    def close(self):
        try:
            self.ws.close()
        except Exception:
            pass
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def run(f, b, scene, artifacts):
    f.start_worker("w1", threads=1, delay_ms=60)
    # 4 tiles x 64 passes, each unit >= 60 ms: at least 15 s of running, well beyond what
    # the page checks need before they cancel it (it never runs to the end).
    job = f.submit(scene, "--spp", 128, "--pass-spp", 2, "--seed", 11, "--name", "browser-test")

    b.call("Page.navigate", url=f.http + "/")
    b.wait_for("document.readyState === 'complete'", 30, "the page to load")
    nav = b.wait_for("""(() => { const n = performance.getEntriesByType('navigation')[0];
        return n && n.loadEventEnd > 0 ? {load: n.loadEventEnd, dcl: n.domContentLoadedEventEnd,
        bytes: n.transferSize} : null; })()""", 30, "the navigation timing")
    first = b.wait_for("""(() => { const m = performance.getEntriesByName('tessera:first-data');
        return m.length ? m[0].startTime : null; })()""", 30, "the first data on the page")
    print("page load time: load event %.1f ms, DOMContentLoaded %.1f ms, first data shown "
          "%.1f ms (Performance API, headless Chromium, loopback)" %
          (nav["load"], nav["dcl"], first))

    # The job list shows the job, and the page picked it.
    row = "document.querySelector('#jobs tr[data-job=\"%s\"]')" % job
    b.wait_for("!!" + row, 20, "the job's row")
    check("browser-test" in b.eval(row + ".textContent"), "the row does not name the job")
    b.wait_for(row + ".getAttribute('aria-selected') === 'true'", 20, "the job to be selected")

    # The image is replaced while the job runs, with more units merged each time.
    img = "document.getElementById('preview')"
    b.wait_for("Number(%s.dataset.loads) >= 1 && %s.naturalWidth === 64" % (img, img), 30,
               "the first preview image")
    units1 = int(b.eval(img + ".dataset.units"))
    loads1 = int(b.eval(img + ".dataset.loads"))
    b.wait_for("Number(%s.dataset.units) > %d && Number(%s.dataset.loads) > %d" %
               (img, units1, img, loads1), 30, "the preview to update")
    units2 = int(b.eval(img + ".dataset.units"))
    j = f.job(job)
    check(j["state"] == "running" and units2 < j["units_total"],
          "the image update was not seen while the job ran (%s, %d/%d units)" %
          (j["state"], units2, j["units_total"]))

    # Keyboard: ']' raises the exposure half a stop and reloads the image.
    loads2 = int(b.eval(img + ".dataset.loads"))
    b.eval("document.activeElement && document.activeElement.blur()")
    b.key("]", "BracketRight")
    b.wait_for("document.getElementById('exposure-val').textContent === '+0.5 EV'", 10,
               "the exposure to follow the ']' key")
    b.wait_for("Number(%s.dataset.loads) > %d" % (img, loads2), 10,
               "the image to reload at the new exposure")

    # Wait for a few error estimates so the screenshot shows the plot, then take it.
    wait_until(lambda: len(f.get_json("/api/jobs/%s/convergence" % job)["points"]) >= 4, 60,
               "four points of the convergence series")
    b.wait_for("document.getElementById('heat-legend').textContent.startsWith('spp')", 10,
               "the heat map legend")
    time.sleep(1.2)  # one more poll, so the plot has the points just seen
    b.screenshot(os.path.join(artifacts, "dashboard.png"))

    # Cancel: the first press arms the button, the second cancels.
    check(f.job(job)["state"] == "running", "the job ended before the cancel test")
    b.eval("document.getElementById('cancel').click()")
    check(b.eval("document.getElementById('cancel').textContent") == "Press again to cancel",
          "the cancel button did not ask for a second press")
    check(f.job(job)["state"] == "running", "one press already cancelled the job")
    b.eval("document.getElementById('cancel').click()")
    wait_until(lambda: f.job(job)["state"] == "cancelled", 10, "the job to be cancelled")
    b.wait_for(row + ".textContent.includes('cancelled')", 10, "the row to show 'cancelled'")
    b.wait_for("document.getElementById('action-msg').textContent.includes('cancelled')", 10,
               "the page to report the cancel")
    check(b.eval("document.getElementById('cancel').disabled"), "cancel stays enabled")
    b.screenshot(os.path.join(artifacts, "dashboard-cancelled.png"))

    errors = b.script_errors()
    check(not errors, "script errors on the page: %s" % errors)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--scene", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--chromium", required=True)
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    f = dashfarm.Farm(args.bin, args.work, "browser")
    b = None
    ok = False
    try:
        b = Browser(args.chromium, f.path("chromium-profile"), f.path("chromium.log"))
        run(f, b, os.path.abspath(args.scene), args.work)
        ok = True
    except (Failure, HttpError, websocket.WebSocketException, OSError) as e:
        print("FAIL:", e)
        f.dump_logs()
        if b:
            try:
                b.screenshot(os.path.join(args.work, "dashboard-failure.png"))
            except Exception:
                pass
    finally:
        if b:
            b.close()
        try:
            f.stop()
        except Failure as e:
            print("FAIL:", e)
            ok = False
    print("PASS" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
