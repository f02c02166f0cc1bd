<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <transform name="toWorld">
      <rotate axis="0 0 0" angle="30"/>
    </transform>
  </camera>
</scene>
