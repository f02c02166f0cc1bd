<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <transform name="toWorld">
      <lookat origin="1 1 1" target="1 1 1" up="0 1 0"/>
    </transform>
  </camera>
</scene>
