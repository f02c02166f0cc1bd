<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <translate value="1 2 3"/>
  </camera>
</scene>
