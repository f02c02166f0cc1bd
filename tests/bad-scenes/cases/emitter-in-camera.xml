<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <emitter type="point">
      <color name="power" value="1"/>
      <point name="position" value="0 1 0"/>
    </emitter>
  </camera>
</scene>
