"""A copy of a scene's folder whose scene names path_guided with a given `minGain`: the
benches that measure the guide itself keep it whatever it gains (minGain 0), which an
--integrator override (it takes the integrator's defaults) cannot say."""
import os
import re
import shutil


def guided_scene(scene, folder, min_gain):
    """Copies scene's folder to `folder` and returns the path of the copy's scene, whose
    first <integrator> element is path_guided with minGain `min_gain`."""
    if os.path.exists(folder):
        shutil.rmtree(folder)
    shutil.copytree(os.path.dirname(os.path.abspath(scene)), folder)
    xml = open(scene).read()
    guided = '<integrator type="path_guided"><float name="minGain" value="%g"/></integrator>' % min_gain
    xml, n = re.subn(r"<integrator[^>]*/>|<integrator.*?</integrator>", guided, xml, count=1,
                     flags=re.S)
    if n != 1:
        raise SystemExit("%s: no <integrator> element to replace" % scene)
    path = os.path.join(folder, os.path.basename(scene))
    with open(path, "w") as out:
        out.write(xml)
    return path
