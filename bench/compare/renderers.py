"""Tessera and Mitsuba 3 as the compare package runs them: standalone renders, each giving
wall seconds, CPU seconds, samples and, against a reference, relMSE."""
import json
import os

from shell import HERE, run  # first: it puts tools/python on the path

import convergence_log  # noqa: E402


def tessera_render(tessera, scene, out, spp, pass_spp, seed, reference=None, halves=False,
                   threads=2, log=None, sampler=None):
    """`tessera render`; with a reference (or `log`) it writes a convergence log and returns
    its rows (convergence_log.read), else []. No --integrator: an overridden integrator loses
    its parameters (maxDepth), so each integrator gets its own scene variant instead.
    `sampler` replaces the scene's sampler (--sampler; it has no parameters to lose)."""
    cmd = [tessera, "render", scene, "--spp", spp, "--pass-spp", pass_spp, "--seed", seed,
           "--threads", threads, "-o", out]
    if sampler:
        cmd += ["--sampler", sampler]
    if reference:
        log = log or out.replace(".exr", ".convergence.csv")
        cmd += ["--reference", reference]
    cmd += ["--log", log] if log else ["--no-log"]
    if halves:
        cmd += ["--write-halves"]
    run(cmd)
    return convergence_log.read(log).rows if log else []


def relmse(tessera, a, b):
    """relMSE of image a against b, by `tessera diff` (the metric of docs/convergence.md)."""
    return json.loads(run([tessera, "diff", a, b, "--json"]))["relmse"]


def self_relmse(tessera, ref):
    """The reference's own expected relMSE from its halves: relMSE(h0, h1) / 4 for equal
    halves (docs/convergence.md, 'Reference noise')."""
    return relmse(tessera, ref.replace(".exr", ".half0.exr"), ref.replace(".exr", ".half1.exr")) / 4


def mitsuba(py, scene, variant, env=None, **kw):
    """mitsuba_run.py in the venv's Python `py` (one variant per process); keyword arguments
    become its options (True: a flag). Returns its JSON."""
    cmd = [py, os.path.join(HERE, "mitsuba_run.py"), scene, variant]
    for k, v in kw.items():
        if v is True:
            cmd.append("--" + k.replace("_", "-"))
        elif v is not None and v is not False:
            cmd += ["--" + k.replace("_", "-"), v]
    return json.loads(run(cmd, env=env))
