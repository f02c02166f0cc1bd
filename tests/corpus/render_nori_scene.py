#!/usr/bin/env python3
"""Renders one scene of the shared Nori corpus with `tessera render` at 1 spp, low resolution.

Exit status: 0 rendered (EXR and PNG written, one-line summary printed), 1 failed,
77 skipped (ctest's SKIP_RETURN_CODE) with the reason on stdout: the corpus is absent, the
file is a <test> file, a mesh it references is missing, or (for --integrator own) the
scene's integrator is not implemented by this build.

Standard library only.
"""
import argparse
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

SKIP = 77
MAX_SIDE = 64


def skip(msg):
    print(f"SKIPPED: {msg}")
    sys.exit(SKIP)


def fail(msg):
    print(f"FAILED: {msg}")
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", required=True)
    ap.add_argument("--scene", required=True)
    ap.add_argument("--corpus", required=True, help="corpus root, for messages and output names")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--integrator", default="own", help="'own' or a Nori integrator name")
    a = ap.parse_args()

    if not os.path.isdir(a.corpus):
        skip(f"the shared Nori corpus is absent ({a.corpus}); set TESSERA_SHARED_DIR")
    if not os.path.isfile(a.scene):
        skip(f"{a.scene} is absent from the shared corpus")
    rel = os.path.relpath(a.scene, a.corpus)

    with open(a.scene, "rb") as f:
        text = f.read().decode("utf-8", "replace")
    try:
        # Nori's files may begin with blank lines before <?xml?>, which ElementTree refuses.
        root = ET.fromstring(text.lstrip())
    except ET.ParseError as e:
        # Not ours to judge here: tessera must then report it, so let it try.
        root = None
        print(f"note: the Python XML parser refuses {rel}: {e}")
    if root is not None and root.tag != "scene":
        skip(f"{rel} has a <{root.tag}> root; test files are checked by the test-file suite")

    width, height = 1280, 720
    own = None
    if root is not None:
        base = os.path.dirname(os.path.abspath(a.scene))
        for s in root.iter("string"):
            if s.get("name") == "filename":
                p = os.path.join(base, s.get("value", ""))
                if not os.path.isfile(p):
                    skip(f"{rel} references {s.get('value')}, which is absent from the corpus")
        cam = root.find("camera")
        if cam is not None:
            for i in cam.findall("integer"):
                try:
                    if i.get("name") == "width":
                        width = int(i.get("value"))
                    elif i.get("name") == "height":
                        height = int(i.get("value"))
                except (TypeError, ValueError):
                    pass
        integ = root.find("integrator")
        if integ is not None:
            own = integ.get("type")

    # Keep the aspect ratio, at most MAX_SIDE pixels on the long side.
    scale = MAX_SIDE / max(width, height, 1)
    res = f"{max(1, round(width * scale))}x{max(1, round(height * scale))}"

    tag = "own" if a.integrator == "own" else a.integrator
    out = os.path.join(a.out, os.path.splitext(rel)[0].replace(os.sep, "__") + f"__{tag}.exr")
    os.makedirs(a.out, exist_ok=True)
    for f in (out, os.path.splitext(out)[0] + ".png"):
        if os.path.exists(f):
            os.remove(f)
    cmd = [a.tessera, "render", a.scene, "--spp", "1", "--resolution", res, "--threads", "1",
           "-o", out]
    if a.integrator != "own":
        cmd += ["--integrator", a.integrator]
    print(" ".join(cmd))
    p = subprocess.run(cmd, capture_output=True, text=True)
    err = p.stderr.strip()
    if p.returncode != 0:
        if a.integrator == "own" and "unknown integrator" in err:
            skip(f"{rel}: its integrator \"{own}\" is not implemented yet ({err})")
        fail(f"{rel}: tessera render exited with {p.returncode}: {err}")
    # The summary is the first line; `render` may add indented detail lines after it (the
    # convergence log's).
    lines = [l for l in p.stdout.splitlines() if l.strip()]
    if not lines or lines[0].startswith(" "):
        fail(f"{rel}: no summary line in {p.stdout!r}")
    print(p.stdout.rstrip())
    m = re.search(r"(\d+) invalid samples", lines[0])
    if not m:
        fail(f"{rel}: the summary does not report invalid samples: {lines[0]}")
    for f in (out, os.path.splitext(out)[0] + ".png"):
        if not os.path.isfile(f) or os.path.getsize(f) == 0:
            fail(f"{rel}: {f} was not written")
    if own and a.integrator == "own" and f" {own} " not in lines[0]:
        fail(f"{rel}: rendered with another integrator than the scene's {own}: {lines[0]}")
    print(f"PASSED: {rel} ({tag})")


if __name__ == "__main__":
    main()
