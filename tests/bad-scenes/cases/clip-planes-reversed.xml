<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <float name="nearClip" value="10"/>
    <float name="farClip" value="1"/>
  </camera>
</scene>
