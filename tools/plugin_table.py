#!/usr/bin/env python3
"""Writes the plugin table of docs/scenes.md from the renderer's sources, so that the reference
and the code cannot disagree (as Mitsuba 3 generates its plugin manual).

Every file under render/src/<folder>/ that registers classes with TESSERA_REGISTER_CLASS opens
with a comment of the form

    /* Plugin `name` (kind): what it is.          or  Plugins `a`, `b` (kinds): ...
     *
     * Parameters:                                or  Parameters (a_* only):
     *   type name[, name2]  description (default X)
     *                       continued description
     *
     * ...
     */

or says "No parameters." The table (plugin, kind, parameters with their defaults, file) goes
between the BEGIN and END markers of docs/scenes.md. With --check nothing is written: the
exit code is 1, with the difference, when docs/scenes.md is not what the sources give.
Python standard library only.

    python3 tools/plugin_table.py           # regenerate docs/scenes.md
    python3 tools/plugin_table.py --check   # fail when it is out of date
"""
import argparse
import difflib
import fnmatch
import glob
import os
import re
import sys

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
BEGIN = "<!-- BEGIN plugin table: written by tools/plugin_table.py from render/src; do not edit -->"
END = "<!-- END plugin table -->"
# The root of a scene file registers like a plugin but is the document itself.
NOT_PLUGINS = {"scene"}
KIND_ORDER = ["integrator", "bsdf", "emitter", "rfilter", "sampler", "camera", "mesh", "test"]
TYPES = {"boolean", "integer", "float", "string", "point", "vector", "color", "transform"}

HEADER = re.compile(r"Plugins? ((?:`[^`]+`(?:, )?)+) \((\w+)\):\s*(.*)", re.S)
PARAM = re.compile(r"^ {2,4}(\w+) +(\w+(?:, \w+)*)  +(.*)$")
REGISTER = re.compile(r'TESSERA_REGISTER_CLASS\(\s*\w+\s*,\s*"([^"]+)"\s*\)')
DEFAULT = re.compile(r"\s*\((default [^()]*(?:\([^()]*\)[^()]*)*|required)\)")


class SourceError(Exception):
    pass


def opening_comment(text, path):
    m = re.match(r"\s*/\*(.*?)\*/", text, re.S)
    if not m:
        raise SourceError("%s: no opening /* ... */ comment" % path)
    return [re.sub(r"^ ?\* ?", "", line, count=1) for line in m.group(1).splitlines()]


def parameter_blocks(lines, path):
    """(applies-to glob or None, [(type, names, description)]) for each Parameters: block."""
    blocks, i = [], 0
    while i < len(lines):
        m = re.match(r"Parameters(?: \(([\w*]+) only\))?:\s*$", lines[i])
        i += 1
        if not m:
            continue
        params = []
        while i < len(lines) and lines[i].startswith("  ") and lines[i].strip():
            p = PARAM.match(lines[i])
            if p and p.group(1) in TYPES:
                params.append([p.group(1), p.group(2), p.group(3).strip()])
            elif params and not p:
                params[-1][2] += " " + lines[i].strip()
            else:
                raise SourceError("%s: cannot read the parameter line %r (expected "
                                  "'  TYPE NAME  DESCRIPTION', TYPE one of %s)"
                                  % (path, lines[i], ", ".join(sorted(TYPES))))
            i += 1
        if not params:
            raise SourceError("%s: a Parameters: line with no parameter under it" % path)
        blocks.append((m.group(1), params))
    return blocks


def entries(lines, names):
    """A comment that holds several plugins describes each in an indented list before its
    Parameters: block, one entry per name or glob (`direct_*`): {name or glob: text}."""
    out, key = {}, None
    for line in lines:
        if line.startswith("Parameters"):
            break
        m = re.match(r"^ {2,4}([\w*]+)  +(.*)$", line)
        if m and any(fnmatch.fnmatch(n, m.group(1)) for n in names):
            key = m.group(1)
            out[key] = m.group(2).strip()
        elif key and line.startswith("      ") and line.strip():
            out[key] += " " + line.strip()
        else:
            key = None
    return out


def summary(text):
    """The first sentence of the header's description, on one line."""
    text = " ".join(text.split())
    m = re.match(r"(.*?[.:])(\s|$)", text)
    return (m.group(1) if m else text).rstrip(":.")


def read_file(path):
    text = open(path, encoding="utf-8").read()
    registered = [n for n in REGISTER.findall(text) if n not in NOT_PLUGINS]
    if not registered:
        return []
    rel = os.path.relpath(path, ROOT)
    lines = opening_comment(text, rel)
    m = HEADER.match(" ".join(" ".join(lines).split()))
    if not m:
        raise SourceError("%s: the opening comment does not start with \"Plugin `name` (kind): \""
                          % rel)
    names = re.findall(r"`([^`]+)`", m.group(1))
    kind = m.group(2)
    kind = kind[:-1] if kind.endswith("s") and kind[:-1] in KIND_ORDER else kind
    if kind not in KIND_ORDER:
        raise SourceError("%s: unknown kind %r (one of %s)" % (rel, kind, ", ".join(KIND_ORDER)))
    if sorted(names) != sorted(registered):
        raise SourceError("%s: the comment names %s but the file registers %s"
                          % (rel, ", ".join(names), ", ".join(registered)))
    blocks = parameter_blocks(lines, rel)
    if not blocks and "No parameters." not in " ".join(" ".join(lines).split()):
        raise SourceError("%s: the comment has neither a Parameters: block nor \"No parameters.\""
                          % rel)
    what = summary(m.group(3))
    listed = entries(lines, names) if len(names) > 1 else {}
    out = []
    for name in names:
        own = [t for key, t in listed.items() if fnmatch.fnmatch(name, key)]
        params = [p for only, ps in blocks if only is None or fnmatch.fnmatch(name, only)
                  for p in ps]
        out.append({"name": name, "kind": kind, "what": what + (": " + own[0] if own else ""),
                    "params": params, "file": rel})
    return out


def parameter_cell(params):
    if not params:
        return "none"
    cells = []
    for typ, names, desc in params:
        m = DEFAULT.search(desc)
        default = m.group(1) if m else None
        if m:
            desc = (desc[:m.start()] + desc[m.end():]).strip()
        names = ", ".join("`%s`" % n for n in names.split(", "))
        head = "%s %s" % (typ, names) + (" (%s)" % default if default else "")
        cells.append("%s: %s" % (head, desc.replace("|", "\\|")))
    return "<br>".join(cells)


def table():
    plugins = []
    for path in sorted(glob.glob(os.path.join(ROOT, "render", "src", "*", "*.cpp"))):
        plugins += read_file(path)
    plugins.sort(key=lambda p: (KIND_ORDER.index(p["kind"]), p["name"]))
    rows = ["| plugin | kind | what | parameters | file |", "|---|---|---|---|---|"]
    for p in plugins:
        rows.append("| `%s` | %s | %s | %s | [%s](../%s) |" % (
            p["name"], p["kind"], p["what"].replace("|", "\\|"), parameter_cell(p["params"]),
            os.path.basename(p["file"]), p["file"]))
    return "\n".join(rows) + "\n"


def render_doc(doc):
    if doc.count(BEGIN) != 1 or doc.count(END) != 1 or doc.index(BEGIN) > doc.index(END):
        raise SourceError("docs/scenes.md must hold the line %s once, then the line %s once"
                          % (BEGIN, END))
    head, rest = doc.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    return head + BEGIN + "\n" + table() + END + tail


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 when docs/scenes.md is out of date")
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs", "scenes.md"))
    args = ap.parse_args()
    try:
        doc = open(args.doc, encoding="utf-8").read()
        new = render_doc(doc)
    except (SourceError, OSError) as e:
        print("plugin_table:", e, file=sys.stderr)
        return 2
    if args.check:
        if new == doc:
            print("%s: the plugin table matches the sources" % args.doc)
            return 0
        sys.stdout.writelines(difflib.unified_diff(doc.splitlines(True), new.splitlines(True),
                                                   args.doc, "from render/src"))
        print("%s is out of date with render/src: run python3 tools/plugin_table.py"
              % args.doc, file=sys.stderr)
        return 1
    if new != doc:
        open(args.doc, "w", encoding="utf-8").write(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
