<nori>
  <camera/>
</nori>
