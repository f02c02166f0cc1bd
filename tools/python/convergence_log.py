"""The one Python reader of Tessera's convergence logs (docs/convergence.md, format v1).

A log is `# key=value` header lines, then a CSV with the columns below; an empty field has
no value. `tessera render`, farm jobs and `tessera report`'s merged CSV all write it, and
the C++ side reads it with `readConvergenceLog` (common/include/tessera/convergence.h).

    log = convergence_log.read("out/a.convergence.csv")
    log.meta["integrator"], log.rows[-1]["relmse"], log.curves()["path_mis"]
"""
import csv

MAGIC = "# tessera convergence log v1"
INTS = ("pass", "samples", "invalid_samples", "est_reliable")
FLOATS = ("seconds", "cpu_seconds", "spp", "spp_min", "est_relmse", "relmse", "mse")


class Log:
    def __init__(self, meta, rows):
        self.meta = meta  # header values by key, as strings ("reference_self_relmse", ...)
        self.rows = rows  # one dict per merged pass; numbers typed, empty fields None

    def curves(self):
        """Rows by curve name, in file order (a report's merged CSV holds several)."""
        out = {}
        for r in self.rows:
            out.setdefault(r["curve"], []).append(r)
        return out

    def self_relmse(self):
        """The reference's own relMSE from the header, 0 when the log does not know it."""
        return float(self.meta.get("reference_self_relmse", 0) or 0)


def _typed(row, path, line):
    out = dict(row)
    for keys, cast in ((INTS, int), (FLOATS, float)):
        for k in keys:
            v = row.get(k)
            try:
                out[k] = None if v in (None, "") else cast(v)
            except ValueError:
                raise ValueError("%s:%d: column %s: '%s' is not a number" % (path, line, k, v))
    return out


def read(path):
    """Reads one log; raises ValueError naming file and line for anything malformed."""
    meta, body, first = {}, [], None
    with open(path, newline="") as f:
        for n, line in enumerate(f, 1):
            if first is None:
                first = line.rstrip("\n")
                if first != MAGIC:
                    raise ValueError("%s:1: not a tessera convergence log (want '%s')" % (path, MAGIC))
                continue
            if line.startswith("#"):
                k, _, v = line[1:].strip().partition("=")
                meta[k.strip()] = v.strip()
            elif line.strip():
                body.append((n, line))
    if first is None:
        raise ValueError("%s: empty file" % path)
    rows = []
    if body:
        header_line = body[0][0]
        reader = csv.DictReader([l for _, l in body])
        for (n, _), row in zip(body[1:], reader):
            if None in row or any(v is None for v in row.values()):
                raise ValueError("%s:%d: %d fields, the header (line %d) has %d" %
                                 (path, n, len(row) - (None in row), header_line,
                                  len(reader.fieldnames)))
            rows.append(_typed(row, path, n))
    return Log(meta, rows)
