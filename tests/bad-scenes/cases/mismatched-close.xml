<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
  </camera>
  <mesh type="obj">
    <string name="filename" value="tri.obj"/>
  </bsdf>
</scene>
