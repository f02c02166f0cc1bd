<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <rfilter type="gaussian">
      <float name="radius" value="0"/>
    </rfilter>
  </camera>
</scene>
