#!/usr/bin/env python3
"""Renders a translated scene with Mitsuba 3 (scalar_rgb) to EXR: render_mitsuba.py IN.xml OUT.exr SEED"""
import sys

import mitsuba as mi

mi.set_variant("scalar_rgb")
scene = mi.load_file(sys.argv[1])
img = mi.render(scene, seed=int(sys.argv[3]))
mi.Bitmap(img).write(sys.argv[2])
