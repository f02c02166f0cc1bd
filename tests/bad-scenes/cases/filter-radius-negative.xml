<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
  <camera type="perspective">
    <integer name="width" value="4"/>
    <integer name="height" value="4"/>
    <rfilter type="box">
      <float name="radius" value="-1"/>
    </rfilter>
  </camera>
</scene>
