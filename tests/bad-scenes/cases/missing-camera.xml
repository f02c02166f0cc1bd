<?xml version="1.0"?>
<scene>
  <integrator type="normals"/>
</scene>
