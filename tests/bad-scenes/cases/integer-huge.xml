<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="99999999999"/>
    <integer name="height" value="4"/>
  </camera>
</scene>
