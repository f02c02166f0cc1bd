<?xml version="1.0"?>
<!-- A tiny scene for the farm's integration tests: a floor, a box and an area light. -->
<scene>
  <integrator type="direct_mis"/>
  <sampler type="independent">
    <integer name="sampleCount" value="16"/>
  </sampler>
  <camera type="perspective">
    <transform name="toWorld">
      <lookat target="0, 0.5, 0" origin="0, 1.5, 4" up="0, 1, 0"/>
    </transform>
    <float name="fov" value="40"/>
    <integer name="width" value="64"/>
    <integer name="height" value="48"/>
  </camera>
  <mesh type="obj">
    <string name="filename" value="meshes/floor.obj"/>
    <bsdf type="diffuse">
      <color name="albedo" value="0.7, 0.7, 0.7"/>
    </bsdf>
  </mesh>
  <mesh type="obj">
    <string name="filename" value="meshes/box.obj"/>
    <bsdf type="diffuse">
      <color name="albedo" value="0.8, 0.3, 0.2"/>
    </bsdf>
  </mesh>
  <mesh type="obj">
    <string name="filename" value="meshes/light.obj"/>
    <emitter type="area">
      <color name="radiance" value="8, 8, 8"/>
    </emitter>
  </mesh>
</scene>
