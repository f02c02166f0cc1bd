<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <transform name="toWorld">
      <matrix value="1 0 0 0 0 1 0 0 0 0 1 0 0 0 0"/>
    </transform>
  </camera>
</scene>
