#!/usr/bin/env python3
"""Runs `tessera test` on one Nori <test> XML file for ctest (stdlib only).

Exit status: that of `tessera test` (0 pass, 1 fail), or 77 (ctest SKIP_RETURN_CODE) with a
message saying why when the file is absent (no shared corpus on this machine) or needs a
mesh that does not exist (the corpus ships without sponza). With --own, a missing file or
mesh is a failure instead: the project's own test files must always run.
"""
import argparse
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

SKIP = 77


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tessera", required=True)
    ap.add_argument("--file", required=True)
    ap.add_argument("--own", action="store_true")
    ap.add_argument("--threads", default="2")
    ap.add_argument("--sampler", help="passed on: replaces every test scene's sampler")
    a = ap.parse_args()

    missing_status = 1 if a.own else SKIP
    if not os.path.isfile(a.file):
        print(f"SKIP: {a.file} does not exist (the shared Nori corpus is not on this machine)"
              if not a.own else f"FAIL: {a.file} does not exist")
        return missing_status
    with open(a.file, "rb") as f:
        text = f.read().lstrip()
    root = ET.fromstring(text)
    if root.tag != "test":
        print(f"FAIL: {a.file} has a <{root.tag}> root, not <test>")
        return 1
    base = os.path.dirname(os.path.abspath(a.file))
    for node in root.iter("string"):
        if node.get("name") == "filename":
            path = os.path.join(base, node.get("value", ""))
            if not os.path.isfile(path):
                print(("SKIP: " if not a.own else "FAIL: ") +
                      f"{a.file} needs {node.get('value')}, which does not exist")
                return missing_status
    sys.stdout.flush()
    cmd = [a.tessera, "test", a.file, "--threads", a.threads]
    if a.sampler:
        cmd += ["--sampler", a.sampler]
    return subprocess.call(cmd)


if __name__ == "__main__":
    sys.exit(main())
