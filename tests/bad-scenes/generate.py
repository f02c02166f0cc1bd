#!/usr/bin/env python3
"""Writes the malformed scenes and meshes of tests/bad-scenes/cases/ and their expectations
(cases.tsv). Run it from anywhere after editing a case; its output is committed.

Each case names the scene to render, where the error must be reported (the base name of the
file, scene or mesh, and its 1-based line as the parser reports it in FILE:LINE:COL) and a
fragment the message must contain. The line numbers are written here by hand, from the text
of each file, not copied from the renderer's output: a wrong line is a test failure.
Python standard library only.
"""
import os
import random
import shutil

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "cases")

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"

CASES = []   # (scene file, expected file, expected line, fragment)
FILES = {}   # name -> bytes


def add_file(name, data):
    assert name not in FILES, name
    FILES[name] = data.encode() if isinstance(data, str) else data


def case(name, text, line, fragment, where=None):
    """A scene case: `text` is written to NAME.xml; the error is expected at `line` of
    `where` (default: the scene itself)."""
    add_file(name + ".xml", text)
    CASES.append((name + ".xml", where or name + ".xml", line, fragment))


def scene(camera_extra="", body="", integrator='  <integrator type="normals"/>\n'):
    """A small valid scene; line numbers:
      1 <?xml?>   2 <scene>   3 integrator   4 <camera>   5 width   6 height
      7.. camera_extra, then </camera>, then `body`, then </scene>."""
    return ('<?xml version="1.0"?>\n'
            "<scene>\n" + integrator +
            '  <camera type="perspective">\n'
            '    <integer name="width" value="4"/>\n'
            '    <integer name="height" value="4"/>\n' + camera_extra +
            "  </camera>\n" + body + "</scene>\n")


def mesh(filename="tri.obj", inner=""):
    return ('  <mesh type="obj">\n'
            '    <string name="filename" value="%s"/>\n' % filename + inner + "  </mesh>\n")


def obj_case(name, obj, line, fragment, obj_name=None, scene_line=None):
    """A mesh case: NAME.obj referenced by NAME.xml (filename at line 9 of the scene). With
    `scene_line` the error is expected in the scene, else at `line` of the OBJ file."""
    obj_name = obj_name or name + ".obj"
    add_file(obj_name, obj)
    text = scene(body=mesh(obj_name))  # line 8 <mesh>, line 9 filename
    if scene_line:
        case(name, text, scene_line, fragment)
    else:
        case(name, text, line, fragment, where=obj_name)


def build():
    add_file("tri.obj", TRI)
    good = scene(body=mesh())
    # Sanity: the base scene renders (checked by the test as the one positive case).
    add_file("good.xml", good)

    # ---- not XML, or broken XML ---------------------------------------------------------
    case("empty-file", "", 1, "the file is empty")
    case("whitespace-only", "\n\n   \n\t\n", 1, "the file is empty")
    # pugixml notices the missing element only at the end of the input (line 3).
    case("not-xml", "This is a scene, honest.\nwidth = 4\n", 3, "No document element found")
    rng = random.Random(7)
    garbage = bytes([0x89, 0x50, 0x4E, 0x47]) + bytes(rng.randrange(256) for _ in range(512))
    add_file("binary-garbage.xml", garbage)
    CASES.append(("binary-garbage.xml", "binary-garbage.xml", 1, "XML error"))
    # Cut in the middle of an attribute of line 9.
    case("truncated", good[:good.index('value="tri')+8], 9, "XML error")
    case("unclosed-tag", scene(body='  <mesh type="obj">\n'
                                    '    <string name="filename" value="tri.obj"/>\n'),
         10, "XML error")
    case("mismatched-close", scene(body='  <mesh type="obj">\n'
                                        '    <string name="filename" value="tri.obj"/>\n'
                                        '  </bsdf>\n'), 10, "XML error")
    case("unquoted-attribute", scene('    <float name=fov value="30"/>\n'), 7, "XML error")
    case("two-roots", good + "<scene>\n</scene>\n", 12, "more than one root element")
    case("wrong-root", "<nori>\n  <camera/>\n</nori>\n", 1,
         "the root element must be <scene> or <test>, not <nori>")
    case("doctype-entities",
         '<?xml version="1.0"?>\n<!DOCTYPE scene [\n  <!ENTITY a "aaaaaaaaaa">\n'
         '  <!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">\n]>\n<scene>&b;</scene>\n', 2,
         "DOCTYPE declarations are not allowed")
    # 40 nested meshes: the parser's depth limit, not the stack, stops it.
    nested = "<scene>\n" + '<mesh type="obj">\n' * 40 + "</mesh>\n" * 40 + "</scene>\n"
    case("deeply-nested-objects", nested, 34, "objects are nested too deeply")
    # 100000 nested unknown elements: neither pugixml nor our walk may recurse per level.
    deep = "<scene>\n" + "<a>" * 100000 + "</a>" * 100000 + "\n</scene>\n"
    case("deeply-nested-tags", deep, 2, "unknown tag <a>")
    case("text-in-scene", scene(body="  hello\n"), 8, 'unexpected text "hello" inside <scene>')

    case("test-root", '<test type="chi2test">\n  <bsdf type="diffuse"/>\n</test>\n', 1, "expected a <scene> root, found <test>")
    case("unknown-tag-binary-name", scene(body="  <m\xe9sh/>\n"), 8, "unknown tag <m\\xc3\\xa9sh>")

    # ---- unknown plugins, tags, attributes, ids -----------------------------------------
    case("unknown-tag-typo", scene('    <flaot name="fov" value="30"/>\n'), 7, "unknown tag <flaot>")
    case("unknown-bsdf", scene(body=mesh(inner='    <bsdf type="velvet"/>\n')), 10,
         'unknown bsdf type "velvet"')
    case("unknown-integrator", scene(integrator='  <integrator type="path_nonsense"/>\n'), 3,
         'unknown integrator type "path_nonsense" (known: ')
    case("unknown-camera", scene().replace('"perspective"', '"orthographic"'), 4,
         'unknown camera type "orthographic"')
    case("missing-type", scene(body="  <bsdf/>\n"), 8, 'is missing the attribute "type"')
    case("unexpected-attribute-id", scene(body=mesh(inner='    <bsdf type="diffuse" id="red"/>\n')),
         10, 'unexpected attribute "id"')
    case("ref-undefined-id", scene(body=mesh(inner='    <ref id="red"/>\n')), 10, "unknown tag <ref>")
    case("property-missing-name", scene('    <float value="30"/>\n'), 7,
         'is missing the attribute "name"')

    # ---- parameters: types, typos, repeats, ranges ---------------------------------------
    case("integer-not-integer", scene().replace('name="width" value="4"', 'name="width" value="4.5"'),
         5, '"4.5" is not an integer')
    case("float-for-integer", scene().replace('<integer name="width" value="4"/>',
                                              '<float name="width" value="4"/>'),
         5, 'property "width" has type float, but integer was expected')
    case("float-not-number", scene('    <float name="fov" value="wide"/>\n'), 7,
         '"wide" is not a number')
    case("boolean-yes", scene(body=mesh(inner='    <boolean name="flip" value="yes"/>\n')), 10,
         '"yes" is neither true nor false')
    case("point-two-numbers", scene('    <point name="origin" value="1, 2"/>\n'), 7,
         "expected three numbers")
    case("color-two-numbers",
         scene(body=mesh(inner='    <bsdf type="diffuse">\n'
                               '      <color name="albedo" value="0.5 0.5"/>\n'
                               '    </bsdf>\n')), 11, "expected three numbers")
    case("unused-parameter-typo", scene('    <float name="fvo" value="30"/>\n'), 7,
         'property "fvo" is not used by camera "perspective" (a typo?)')
    case("unused-parameter-mesh", scene(body=mesh(inner='    <float name="scale" value="2"/>\n')),
         10, 'property "scale" is not used by mesh "obj"')
    case("parameter-twice", scene('    <integer name="width" value="8"/>\n'), 7,
         'property "width" is set twice (first at line 5)')
    case("integer-huge", scene().replace('name="width" value="4"', 'name="width" value="99999999999"'),
         5, "is out of range")
    case("width-too-large", scene().replace('name="width" value="4"', 'name="width" value="100000"'),
         5, 'property "width": is larger than 65536')
    case("width-zero", scene().replace('name="width" value="4"', 'name="width" value="0"'),
         5, 'property "width": must be positive')
    case("height-negative", scene().replace('name="height" value="4"', 'name="height" value="-4"'),
         6, 'property "height": must be positive')
    case("fov-nan", scene('    <float name="fov" value="nan"/>\n'), 7, "is not a finite float")
    case("fov-inf", scene('    <float name="fov" value="-inf"/>\n'), 7, "is not a finite float")
    case("float-huge", scene('    <float name="fov" value="1e40"/>\n'), 7, "is not a finite float")
    case("fov-out-of-range", scene('    <float name="fov" value="180"/>\n'), 7,
         'property "fov": must lie in (0, 180) degrees')
    case("clip-planes-reversed", scene('    <float name="nearClip" value="10"/>\n'
                                       '    <float name="farClip" value="1"/>\n'), 8,
         "needs 0 <= nearClip < farClip")
    case("sample-count-zero", scene(body='  <sampler type="independent">\n'
                                         '    <integer name="sampleCount" value="0"/>\n'
                                         '  </sampler>\n'), 9,
         'property "sampleCount": must be positive')

    # ---- scene structure ----------------------------------------------------------------
    case("missing-camera", '<?xml version="1.0"?>\n<scene>\n  <integrator type="normals"/>\n'
         "</scene>\n", 2, "the scene has no camera")
    case("missing-integrator", scene(integrator=""), 2, "the scene has no integrator")
    case("two-cameras", scene(body='  <camera type="perspective"/>\n'), 8,
         "the scene has more than one camera")
    case("two-integrators", scene(body='  <integrator type="normals"/>\n'), 8,
         "the scene has more than one integrator")
    case("two-bsdfs", scene(body=mesh(inner='    <bsdf type="diffuse"/>\n'
                                            '    <bsdf type="mirror"/>\n')), 11,
         "a mesh can have only one bsdf")
    case("emitter-at-top-level", scene(body='  <emitter type="area">\n'
                                            '    <color name="radiance" value="1"/>\n'
                                            '  </emitter>\n'), 8,
         'emitter "area" must be nested inside a mesh')
    case("point-emitter-in-mesh",
         scene(body=mesh(inner='    <emitter type="point">\n'
                               '      <point name="position" value="0 1 0"/>\n'
                               '      <color name="power" value="1"/>\n'
                               '    </emitter>\n')), 10, "cannot be nested inside a mesh")
    case("emitter-in-camera", scene('    <emitter type="point">\n'
                                    '      <color name="power" value="1"/>\n'
                                    '      <point name="position" value="0 1 0"/>\n'
                                    '    </emitter>\n'), 7,
         "cannot be nested inside a camera")
    case("bsdf-in-scene", scene(body='  <bsdf type="diffuse"/>\n'), 8,
         "cannot be nested inside a scene")
    case("area-emitter-no-radiance", scene(body=mesh(inner='    <emitter type="area"/>\n')), 10,
         'missing required color property "radiance"')
    case("area-emitter-negative", scene(body=mesh(inner='    <emitter type="area">\n'
                                                        '      <color name="radiance" value="1 -1 1"/>\n'
                                                        '    </emitter>\n')), 11,
         'property "radiance": must be finite and non-negative')

    # ---- transforms ---------------------------------------------------------------------
    def cam_tf(inner):
        return scene('    <transform name="toWorld">\n' + inner + "    </transform>\n")
    case("matrix-singular", cam_tf('      <matrix value="0 0 0 0  0 0 0 0  0 0 0 0  0 0 0 1"/>\n'),
         8, "<matrix> is singular")
    case("matrix-nan", cam_tf('      <matrix value="1 0 0 0  0 nan 0 0  0 0 1 0  0 0 0 1"/>\n'),
         8, "is not a finite float")
    case("matrix-15-numbers", cam_tf('      <matrix value="1 0 0 0 0 1 0 0 0 0 1 0 0 0 0"/>\n'),
         8, "<matrix> needs 16 numbers, got 15")
    case("scale-zero", cam_tf('      <scale value="1 0 1"/>\n'), 8,
         "<scale> with a zero factor is singular")
    case("rotate-zero-axis", cam_tf('      <rotate axis="0 0 0" angle="30"/>\n'), 8,
         "<rotate> axis must not be zero")
    case("lookat-degenerate", cam_tf('      <lookat origin="1 1 1" target="1 1 1" up="0 1 0"/>\n'),
         8, "<lookat> is degenerate")
    case("translate-outside-transform", scene('    <translate value="1 2 3"/>\n'), 7,
         "<translate> may appear only inside <transform>")
    case("transform-unknown-step", cam_tf('      <shear value="1"/>\n'), 8,
         "<shear> is not allowed inside <transform>")
    # A finite but enormous scale turns finite vertices into infinities.
    add_file("unit.obj", TRI)
    case("mesh-transform-overflow",
         scene(body=mesh("unit.obj", '    <transform name="toWorld">\n'
                                     '      <scale value="3e38"/>\n'
                                     '      <scale value="3e38"/>\n'
                                     '    </transform>\n')), 2,
         "vertex is not finite after applying toWorld", where="unit.obj")

    # ---- filters and BSDF parameters ----------------------------------------------------
    case("filter-radius-zero", scene('    <rfilter type="gaussian">\n'
                                     '      <float name="radius" value="0"/>\n'
                                     '    </rfilter>\n'), 8,
         'property "radius": must lie in (0, 16] pixels')
    case("filter-radius-negative", scene('    <rfilter type="box">\n'
                                         '      <float name="radius" value="-1"/>\n'
                                         '    </rfilter>\n'), 8, 'property "radius"')
    case("filter-stddev-zero", scene('    <rfilter type="gaussian">\n'
                                     '      <float name="stddev" value="0"/>\n'
                                     '    </rfilter>\n'), 8, 'property "stddev": must be positive')
    case("two-filters", scene('    <rfilter type="box"/>\n    <rfilter type="tent"/>\n'), 8,
         "a camera can have only one rfilter")

    def bsdf(type_, inner):
        return scene(body=mesh(inner='    <bsdf type="%s">\n' % type_ + inner + "    </bsdf>\n"))
    case("dielectric-ior-zero", bsdf("dielectric", '      <float name="intIOR" value="0"/>\n'),
         11, 'property "intIOR": must be positive')
    case("dielectric-ext-ior-negative",
         bsdf("dielectric", '      <float name="extIOR" value="-1.5"/>\n'), 11,
         'property "extIOR": must be positive')
    case("microfacet-alpha-negative", bsdf("microfacet", '      <float name="alpha" value="-0.1"/>\n'),
         11, 'property "alpha": must be positive')
    case("microfacet-kd-negative", bsdf("microfacet", '      <color name="kd" value="-0.5 0.2 0.2"/>\n'),
         11, 'property "kd": must lie in [0, 1]')
    case("diffuse-albedo-negative", bsdf("diffuse", '      <color name="albedo" value="0.5 -0.1 0.5"/>\n'),
         11, 'property "albedo": must be finite and non-negative')

    # ---- mesh files ----------------------------------------------------------------------
    case("mesh-missing-file", scene(body=mesh("no-such-mesh.obj")), 9,
         'cannot open mesh file "no-such-mesh.obj"')
    add_file("a-folder.obj/README", "A folder whose name ends in .obj.\n")
    case("mesh-is-a-folder", scene(body=mesh("a-folder.obj")), 9, "not a regular file")
    case("mesh-no-filename", scene(body='  <mesh type="obj"/>\n'), 8,
         'missing required string property "filename"')
    obj_case("obj-index-out-of-range", TRI.replace("f 1 2 3", "f 1 2 4"), 4,
             "vertex index 4 is out of range (there are 3 so far)")
    obj_case("obj-index-zero", TRI.replace("f 1 2 3", "f 0 1 2"), 4, "vertex index 0 is out of range")
    obj_case("obj-negative-index", TRI.replace("f 1 2 3", "f -1 -2 -4"), 4,
             "vertex index -4 is out of range")
    obj_case("obj-index-overflow", TRI.replace("f 1 2 3", "f 1 2 99999999999"), 4,
             'bad vertex index "99999999999"')
    obj_case("obj-texture-index", "vt 0 0\n" + TRI.replace("f 1 2 3", "f 1/1 2/2 3/1"), 5,
             "texture index 2 is out of range")
    obj_case("obj-normal-index", "vn 0 0 1\n" + TRI.replace("f 1 2 3", "f 1//1 2//1 3//3"), 5,
             "normal index 3 is out of range")
    obj_case("obj-bad-face-vertex", TRI.replace("f 1 2 3", "f 1// 2// 3//"), 4, 'bad face vertex "1//"')
    obj_case("obj-face-two-vertices", TRI.replace("f 1 2 3", "f 1 2"), 4,
             "a face needs at least 3 vertices, this one has 2")
    obj_case("obj-bad-coordinate", TRI.replace("v 1 0 0", "v 1 zero 0"), 2, 'bad vertex coordinate "zero"')
    obj_case("obj-missing-coordinate", TRI.replace("v 1 0 0", "v 1 0"), 2, "missing vertex coordinate")
    obj_case("obj-nan-coordinate", TRI.replace("v 0 1 0", "v 0 nan 0"), 3, 'vertex coordinate "nan" is not finite')
    obj_case("obj-huge-coordinate", TRI.replace("v 0 1 0", "v 0 1e39 0"), 3,
             'vertex coordinate "1e39" is out of range')
    obj_case("obj-unknown-statement", "# a comment\n" + TRI + "bevel 3\n", 6,
             'unknown OBJ statement "bevel"')
    obj_case("obj-empty", "", 0, 'mesh "obj-empty.obj" has no faces', scene_line=9)
    obj_case("obj-vertices-only", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", 0, "has no faces", scene_line=9)
    obj_case("obj-only-degenerate", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\nf 3 3 3\n", 0,
             "has only degenerate (zero-area) triangles", scene_line=9)
    obj_case("obj-normal-overflows", "v -3e38 -3e38 0\nv 3e38 -3e38 0\nv 0 3e38 0\nf 1 2 3\n", 0,
             "is too large for float arithmetic", scene_line=9)
    bad = bytes(rng.randrange(256) for _ in range(300))
    add_file("obj-binary-garbage.obj", b"v 0 0 0\n" + bad.replace(b"\n", b" "))
    case("obj-binary-garbage", scene(body=mesh("obj-binary-garbage.obj")), 2,
         'unknown OBJ statement "\\x',
         where="obj-binary-garbage.obj")


def main():
    build()
    shutil.rmtree(OUT, ignore_errors=True)
    for name, data in FILES.items():
        p = os.path.join(OUT, name)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        with open(p, "wb") as f:
            f.write(data)
    with open(os.path.join(HERE, "cases.tsv"), "w") as f:
        f.write("# scene\texpected file\texpected line\tmessage fragment (generated by "
                "generate.py)\n")
        for s, w, line, frag in CASES:
            assert "\t" not in frag and "\n" not in frag
            f.write("%s\t%s\t%d\t%s\n" % (s, w, line, frag))
    print("%d cases" % len(CASES))


if __name__ == "__main__":
    main()
