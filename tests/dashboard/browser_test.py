#!/usr/bin/env python3
"""The dashboard in a real browser (label `integration`): headless Chromium, driven over the
DevTools protocol, against a coordinator and a slowed-down worker on loopback.

Checks: the page loads without script errors, the job list shows the job with its age and
the address bar links to it; a finished target-error job's bar is full; the preview image is
replaced while the job runs; the keyboard changes the exposure; the worker's row names its
job, the unit list fills, the heat map has a colour bar and switching its mode moves nothing
else; the EXR download; state and name filters; drain and enable a worker; cancel (two
presses), retry, delete (two presses); a failed job opened from its link shows its error on
one line and its failed unit with the error. Prints the page's load time from the
Performance API and saves screenshots as test artifacts. Run by run_browser_test.sh, which skips (77) when Chromium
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

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
import farm_harness  # noqa: E402
from farm_harness import Failure, HttpError, check, wait_until  # noqa: E402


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
        farm_harness.PROCS.append(self.proc)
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
        # The whole page, also what lies below the window (units, workers).
        size = self.call("Page.getLayoutMetrics")["cssContentSize"]
        data = self.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                         clip={"x": 0, "y": 0, "width": size["width"],
                               "height": size["height"], "scale": 1})["data"]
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


def failing_scene(f, scene):
    """A copy of the scene whose BSDF no worker knows: with --no-validate it fails on them."""
    d = f.path("failing")
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(os.path.dirname(scene), d)
    # A long name: the job's error is longer than the page is wide.
    xml = open(scene).read().replace('"diffuse"', '"no_such_bsdf_whose_name_is_long"', 1)
    path = os.path.join(d, "failing.xml")
    open(path, "w").write(xml)
    return path


def rect(b, element_id):
    return b.eval("(() => { const r = document.getElementById('%s').getBoundingClientRect(); "
                  "return [r.x, r.y, r.width, r.height]; })()" % element_id)


def run(f, b, scene, artifacts):
    f.start_worker("w1", threads=1, delay_ms=60)
    # A target-error job first: once done, its bar is full and it names no unit total.
    adaptive = f.submit(scene, "--target-error", "0.01", "--max-spp", 64, "--pass-spp", 2,
                        "--name", "adaptive")[0]
    wait_until(lambda: f.api_job(adaptive)["state"] == "done", 120, "the target-error job")
    # 4 tiles x 64 passes, each unit >= 60 ms: at least 15 s of running, well beyond what
    # the page checks need before they cancel it (it never runs to the end).
    job = f.submit(scene, "--spp", 128, "--pass-spp", 2, "--seed", 11, "--name", "browser-test")[0]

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

    # The job list shows the job, and the page picked it and links to it.
    row = "document.querySelector('#jobs tr[data-job=\"%s\"]')" % job
    b.wait_for("!!" + row, 20, "the job's row")
    check("browser-test" in b.eval(row + ".textContent"), "the row does not name the job")
    b.wait_for(row + ".getAttribute('aria-selected') === 'true'", 20, "the job to be selected")
    check(b.eval("location.hash") == "#job=" + job, "the address bar does not link to the job")
    check("ago" in b.eval(row + ".cells[3].textContent"), "no age in the Submitted column")
    arow = "document.querySelector('#jobs tr[data-job=\"%s\"]')" % adaptive
    check(b.eval("parseFloat(%s.querySelector('.bar > i').style.width)" % arow) == 100 and
          "/" not in b.eval(arow + ".cells[4].textContent"),
          "a finished target-error job shows %r" % b.eval(arow + ".cells[4].textContent"))

    # The image is replaced while the job runs, with more units merged each time.
    img = "document.getElementById('preview')"
    b.wait_for("Number(%s.dataset.loads) >= 1 && %s.naturalWidth === 64" % (img, img), 30,
               "the first preview image")
    units1 = int(b.eval(img + ".dataset.units"))
    loads1 = int(b.eval(img + ".dataset.loads"))
    b.wait_for("Number(%s.dataset.units) > %d && Number(%s.dataset.loads) > %d" %
               (img, units1, img, loads1), 30, "the preview to update")
    units2 = int(b.eval(img + ".dataset.units"))
    j = f.api_job(job)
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

    # The worker's row says which job it renders; the units table lists the job's units.
    wrow = "document.querySelector('#workers tr[data-worker]')"
    b.wait_for("%s && %s.cells[2].textContent.includes('%s')" % (wrow, wrow, job), 20,
               "the worker's row to name its job")
    b.wait_for("document.querySelectorAll('#units tbody tr').length > 0", 20, "the unit list")
    check("done" in b.eval("document.querySelector('#units tbody').textContent"),
          "no merged unit in the unit list")

    # Wait for a few error estimates so the screenshot shows the plot, then take it.
    wait_until(lambda: len(f.get_json("/api/jobs/%s/convergence" % job)["points"]) >= 4, 60,
               "four points of the convergence series")
    b.wait_for("Number(document.getElementById('conv').dataset.points) >= 4", 10,
               "the plot's points")
    b.wait_for("document.getElementById('heat-bar').dataset.drawn === '1' && "
               "document.querySelectorAll('#heat-legend span').length === 3", 10,
               "the heat map's colour bar")
    # Switching the heat map's mode moves nothing else on the page.
    before = rect(b, "conv-fig")
    b.key("h", "KeyH")
    b.wait_for("document.getElementById('heat-mode').value === 'rel_mse'", 5, "the error mode")
    time.sleep(1.2)  # a poll redraws in the new mode
    check(rect(b, "conv-fig") == before, "the plot moved when the heat map switched mode: %s -> %s"
          % (before, rect(b, "conv-fig")))
    check("relMSE" in b.eval("document.getElementById('heat-legend').textContent"),
          "the legend does not name the error scale")
    check(b.eval("document.getElementById('conv-target').hidden"),
          "the plot's caption names a target line for a fixed-spp job")
    b.screenshot(os.path.join(artifacts, "dashboard-error-map.png"))
    b.key("h", "KeyH")
    time.sleep(1.2)  # one more poll, so the plot has the points just seen
    b.screenshot(os.path.join(artifacts, "dashboard.png"))

    # A 1024-px window: the jobs table fits, every column in view without a scrollbar.
    b.call("Emulation.setDeviceMetricsOverride", width=1024, height=900, deviceScaleFactor=1,
           mobile=False)
    time.sleep(0.3)
    fits = ("(() => { const t = document.getElementById('jobs');"
            " const m = t.parentElement.getBoundingClientRect();"
            " return Array.from(t.querySelectorAll('th')).map(h => h.getBoundingClientRect())"
            ".every(r => r.right <= m.right + 1) && t.scrollWidth <= t.parentElement.clientWidth + 1;"
            " })()")
    b.screenshot(os.path.join(artifacts, "dashboard-1024.png"))
    check(b.eval(fits), "the jobs table overflows a 1024-px window: %s px wide" %
          b.eval("document.getElementById('jobs').scrollWidth"))
    b.call("Emulation.clearDeviceMetricsOverride")
    time.sleep(0.3)

    # A unit's log: its number in the unit list opens what the worker logged rendering it.
    b.wait_for("document.querySelector('#units a.unit-log-link') !== null", 10,
               "the unit list's log links")
    b.eval("document.querySelector('#units a.unit-log-link').click()")
    b.wait_for("!document.getElementById('unit-log').hidden && "
               "document.getElementById('unit-log-body').textContent.includes('rendered')", 10,
               "the unit's log")
    b.eval("document.getElementById('unit-log').scrollIntoView()")
    b.screenshot(os.path.join(artifacts, "dashboard-unit-log.png"))
    b.eval("document.getElementById('unit-log-close').click()")

    # The EXR download: a partial EXR of the running job.
    magic = b.eval("fetch('/api/jobs/%s/image.exr').then(r => r.arrayBuffer())"
                   ".then(a => Array.from(new Uint8Array(a.slice(0, 4))))" % job)
    check(magic == [0x76, 0x2f, 0x31, 0x01], "image.exr is not an EXR: %s" % magic)
    b.eval("document.getElementById('download-exr').click()")
    b.wait_for("document.getElementById('action-msg').textContent.includes('downloaded %s-partial.exr')"
               % job, 10, "the download to be reported")

    # Filters: a state filter hides the running job, the name filter finds it.
    b.eval("(() => { const s = document.getElementById('filter-state'); s.value = 'done';"
           " s.dispatchEvent(new Event('input')); })()")
    check(b.eval("!" + row), "the state filter did not hide the running job")
    b.eval("(() => { const s = document.getElementById('filter-state'); s.value = '';"
           " s.dispatchEvent(new Event('input')); const n = document.getElementById('filter-name');"
           " n.value = 'browser'; n.dispatchEvent(new Event('input')); })()")
    check(b.eval("!!" + row) and b.eval("!" + arow), "the name filter did not keep only the job")
    b.eval("(() => { const n = document.getElementById('filter-name'); n.value = '';"
           " n.dispatchEvent(new Event('input')); })()")

    # Worker control: drain from the page, the API shows it, enable again.
    b.eval(wrow + ".querySelector('button').click()")  # the first button: Drain
    wait_until(lambda: f.get_json("/api/workers")["workers"][0]["mode"] == "drain", 10,
               "the worker to drain")
    b.wait_for("document.getElementById('worker-msg').textContent.includes('drain')", 10,
               "the page to report the drain")
    b.wait_for("[...%s.querySelectorAll('button')].some(x => x.textContent === 'Enable')" % wrow,
               10, "the Enable button")
    b.eval("[...%s.querySelectorAll('button')].find(x => x.textContent === 'Enable').click()" % wrow)
    wait_until(lambda: f.get_json("/api/workers")["workers"][0]["mode"] == "active", 10,
               "the worker to take work again")

    # Pause: the job shows paused and the button turns into Resume; Resume takes it back.
    b.eval("document.getElementById('pause').click()")
    wait_until(lambda: f.api_job(job)["state"] == "paused", 10, "the job to be paused")
    b.wait_for(row + ".textContent.includes('paused')", 10, "the row to show 'paused'")
    b.wait_for("document.getElementById('pause').textContent === 'Resume job'", 10,
               "the Resume button")
    b.screenshot(os.path.join(artifacts, "dashboard-paused.png"))
    b.eval("document.getElementById('pause').click()")
    wait_until(lambda: f.api_job(job)["state"] == "running", 10, "the job to be resumed")
    b.wait_for("document.getElementById('pause').textContent === 'Pause job'", 10,
               "the Pause button")

    # Cancel: the first press arms the button, the second cancels.
    check(f.api_job(job)["state"] == "running", "the job ended before the cancel test")
    b.eval("document.getElementById('cancel').click()")
    check(b.eval("document.getElementById('cancel').textContent") == "Press again to cancel",
          "the cancel button did not ask for a second press")
    check(f.api_job(job)["state"] == "running", "one press already cancelled the job")
    b.eval("document.getElementById('cancel').click()")
    wait_until(lambda: f.api_job(job)["state"] == "cancelled", 10, "the job to be cancelled")
    b.wait_for(row + ".textContent.includes('cancelled')", 10, "the row to show 'cancelled'")
    b.wait_for("document.getElementById('action-msg').textContent.includes('cancelled')", 10,
               "the page to report the cancel")
    check(b.eval("document.getElementById('cancel').disabled"), "cancel stays enabled")
    b.screenshot(os.path.join(artifacts, "dashboard-cancelled.png"))

    # Retry brings it back; delete (two presses) removes it.
    b.wait_for("!document.getElementById('retry').disabled", 10, "the retry button")
    b.eval("document.getElementById('retry').click()")
    wait_until(lambda: f.api_job(job)["state"] in ("queued", "running"), 10,
               "the job to be retried")
    b.eval("document.getElementById('delete').click()")
    check(f.api_job(job)["state"] in ("queued", "running"), "one press already deleted the job")
    b.eval("document.getElementById('delete').click()")
    wait_until(lambda: job not in [x["id"] for x in f.get_json("/api/jobs")["jobs"]], 10,
               "the job to be deleted")
    b.wait_for("!" + row, 10, "the deleted job's row to go")

    # A failed job opened from its link: one line of error, its failed units listed.
    failed = f.submit(failing_scene(f, scene), "--no-validate", "--spp", 2, "--name", "failing")[0]
    wait_until(lambda: f.api_job(failed)["state"] == "failed", 60, "the failing job to fail")
    # A fresh load of the link (a hash change alone would not reload the page).
    b.call("Page.navigate", url="about:blank")
    b.wait_for("location.href === 'about:blank'", 10, "a blank page")
    b.call("Page.navigate", url=f.http + "/#job=" + failed)
    b.wait_for("document.readyState === 'complete'", 30, "the page to load again")
    b.wait_for("document.getElementById('job-title').textContent.includes('%s')" % failed, 20,
               "the linked job to open")
    b.wait_for("!document.getElementById('job-error').hidden", 10, "the job's error")
    # Nothing of it was merged: no image is asked for, and the page does not claim the
    # coordinator is away.
    b.wait_for("document.getElementById('preview-info').textContent.includes('no unit merged')",
               10, "the preview to say there is no image")
    check(b.eval("document.getElementById('preview').hidden"), "an empty job shows a broken image")
    status = b.eval("document.getElementById('status').textContent")
    check(status.startswith("updated"), "the status line says %r for a failed job" % status)
    lines = b.eval("(() => { const e = document.getElementById('job-error');"
                   " return e.getBoundingClientRect().height /"
                   " parseFloat(getComputedStyle(e).lineHeight); })()")
    check(lines < 1.5, "the error takes %.1f lines" % lines)
    b.eval("(() => { const c = document.getElementById('units-failed'); c.checked = true;"
           " c.dispatchEvent(new Event('change')); })()")
    b.wait_for("document.querySelectorAll('#units tbody tr').length === 1 && "
               "document.querySelector('#units tbody').textContent.includes('no_such_bsdf')",
               20, "the failed unit with its errors")
    b.screenshot(os.path.join(artifacts, "dashboard-failed.png"))
    err = "document.getElementById('job-error')"
    check(b.eval("%s.scrollWidth > %s.clientWidth" % (err, err)),
          "the error is not cut to one line (or too short to test it)")
    b.eval(err + ".click()")
    check(b.eval("%s.scrollWidth <= %s.clientWidth + 1 && %s.getBoundingClientRect().height > "
                 "1.5 * parseFloat(getComputedStyle(%s).lineHeight)" % (err, err, err, err)),
          "a click did not show the whole error")

    # The target-error job, opened by changing the link: its plot names the target line.
    b.eval("location.hash = '#job=%s'" % adaptive)
    b.wait_for("document.getElementById('job-title').textContent.includes('%s')" % adaptive, 20,
               "the job of the new link to open")
    b.wait_for("!document.getElementById('conv-target').hidden", 10,
               "the caption to name the target line")
    b.screenshot(os.path.join(artifacts, "dashboard-target-error.png"))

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
    farm_harness.ARGS = args
    f = farm_harness.Farm("browser", http=True)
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
