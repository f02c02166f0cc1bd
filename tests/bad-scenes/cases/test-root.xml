<test type="chi2test">
  <bsdf type="diffuse"/>
</test>
