#!/usr/bin/env python3
"""Translates a Nori scene into a Mitsuba 3 scene (stdlib only), for the reference comparison.

Usage: nori2mitsuba.py NORI.xml OUT.xml [--spp N] [--width W --height H]
                       [--camera-convention nori|nori2015]

Mapping: mesh/obj -> shape obj (face_normals when the OBJ has no vn lines), diffuse albedo ->
diffuse reflectance, mirror -> conductor with material "none", dielectric -> dielectric
(int_ior/ext_ior), area emitter -> area radiance, perspective camera -> perspective sensor
with fov_axis x (today's Nori and Mitsuba 3 map film x alike, so the transform is copied as it
is; --camera-convention nori2015 adds the x-mirror that the 2015 course code's camera implies), box
reconstruction filter (the comparison renders Tessera with a box filter too), integrator ->
path with max_depth -1. Anything else is an error: a silent approximation would make the
comparison meaningless.
"""
import argparse
import os
import sys
import xml.etree.ElementTree as ET


def fail(msg):
    sys.exit(f"nori2mitsuba: {msg}")


def props(node):
    return {c.get("name"): (c.tag, c.get("value")) for c in node if c.get("name") and c.tag != "transform"}


def transform(node, name, out_parent, extra_first=None):
    t = node.find("transform")
    if t is None and extra_first is None:
        return
    mt = ET.SubElement(out_parent, "transform", name=name)
    if extra_first is not None:
        ET.SubElement(mt, extra_first[0], **extra_first[1])
    if t is None:
        return
    for step in t:
        if step.tag in ("translate", "scale"):
            ET.SubElement(mt, step.tag, value=step.get("value"))
        elif step.tag == "rotate":
            ET.SubElement(mt, "rotate", value=step.get("axis"), angle=step.get("angle"))
        elif step.tag == "lookat":
            ET.SubElement(mt, "lookat", origin=step.get("origin"), target=step.get("target"),
                          up=step.get("up", "0, 1, 0"))
        elif step.tag == "matrix":
            ET.SubElement(mt, "matrix", value=step.get("value"))
        else:
            fail(f"unsupported transform step <{step.tag}>")


def rgb(parent, name, value):
    ET.SubElement(parent, "rgb", name=name, value=value)


def bsdf(node, parent):
    kind = node.get("type") if node is not None else "diffuse"
    p = props(node) if node is not None else {}
    if kind == "diffuse":
        b = ET.SubElement(parent, "bsdf", type="diffuse")
        rgb(b, "reflectance", p.get("albedo", ("color", "0.5"))[1])
    elif kind == "mirror":
        b = ET.SubElement(parent, "bsdf", type="conductor")
        ET.SubElement(b, "string", name="material", value="none")
    elif kind == "dielectric":
        b = ET.SubElement(parent, "bsdf", type="dielectric")
        ET.SubElement(b, "float", name="int_ior", value=p.get("intIOR", ("float", "1.5046"))[1])
        ET.SubElement(b, "float", name="ext_ior", value=p.get("extIOR", ("float", "1.000277"))[1])
    else:
        fail(f"BSDF \"{kind}\" has no exact Mitsuba counterpart here")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("nori")
    ap.add_argument("out")
    ap.add_argument("--spp", type=int)
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--camera-convention", choices=("nori", "nori2015"), default="nori",
                    help="the convention the scene is rendered with in Tessera")
    a = ap.parse_args()
    base = os.path.dirname(os.path.abspath(a.nori))
    with open(a.nori, "rb") as f:
        root = ET.fromstring(f.read().lstrip())
    if root.tag != "scene":
        fail("the root is not <scene>")
    out = ET.Element("scene", version="3.0.0")
    integ = ET.SubElement(out, "integrator", type="path")
    ET.SubElement(integ, "integer", name="max_depth", value="-1")

    cam = root.find("camera")
    if cam is None or cam.get("type") != "perspective":
        fail("needs a perspective camera")
    cp = props(cam)
    s = ET.SubElement(out, "sensor", type="perspective")
    ET.SubElement(s, "string", name="fov_axis", value="x")
    ET.SubElement(s, "float", name="fov", value=cp.get("fov", ("float", "30"))[1])
    ET.SubElement(s, "float", name="near_clip", value=cp.get("nearClip", ("float", "1e-4"))[1])
    ET.SubElement(s, "float", name="far_clip", value=cp.get("farClip", ("float", "1e4"))[1])
    mirror = ("scale", {"value": "-1, 1, 1"}) if a.camera_convention == "nori2015" else None
    transform(cam, "to_world", s, extra_first=mirror)
    sampler = root.find("sampler")
    spp = a.spp or int(props(sampler).get("sampleCount", ("integer", "1"))[1]) if sampler is not None else (a.spp or 1)
    sm = ET.SubElement(s, "sampler", type="independent")
    ET.SubElement(sm, "integer", name="sample_count", value=str(spp))
    film = ET.SubElement(s, "film", type="hdrfilm")
    ET.SubElement(film, "integer", name="width", value=str(a.width or cp.get("width", ("integer", "1280"))[1]))
    ET.SubElement(film, "integer", name="height", value=str(a.height or cp.get("height", ("integer", "720"))[1]))
    ET.SubElement(film, "string", name="pixel_format", value="rgb")
    ET.SubElement(film, "rfilter", type="box")

    for em in root.findall("emitter"):
        fail(f"top-level emitter \"{em.get('type')}\" is not translated")
    for mesh in root.findall("mesh"):
        if mesh.get("type") != "obj":
            fail(f"mesh type \"{mesh.get('type')}\"")
        mp = props(mesh)
        fn = os.path.join(base, mp["filename"][1])
        sh = ET.SubElement(out, "shape", type="obj")
        ET.SubElement(sh, "string", name="filename", value=fn)
        with open(fn) as f:
            has_normals = any(line.startswith("vn ") for line in f)
        if not has_normals:
            ET.SubElement(sh, "boolean", name="face_normals", value="true")
        transform(mesh, "to_world", sh)
        bsdf(mesh.find("bsdf"), sh)
        em = mesh.find("emitter")
        if em is not None:
            if em.get("type") != "area":
                fail(f"emitter \"{em.get('type')}\"")
            e = ET.SubElement(sh, "emitter", type="area")
            rgb(e, "radiance", props(em)["radiance"][1])
    ET.indent(out)
    ET.ElementTree(out).write(a.out, encoding="utf-8", xml_declaration=True)


if __name__ == "__main__":
    main()
