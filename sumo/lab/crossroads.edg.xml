<!-- One 4 m lane each way (mat: 0.4 m), 3 m/s (mat: 0.3 m/s). -->
<edges>
  <edge id="S2C" from="S" to="C" numLanes="1" speed="3.0" width="4.0"/>
  <edge id="C2S" from="C" to="S" numLanes="1" speed="3.0" width="4.0"/>
  <edge id="N2C" from="N" to="C" numLanes="1" speed="3.0" width="4.0"/>
  <edge id="C2N" from="C" to="N" numLanes="1" speed="3.0" width="4.0"/>
  <edge id="E2C" from="E" to="C" numLanes="1" speed="3.0" width="4.0"/>
  <edge id="C2E" from="C" to="E" numLanes="1" speed="3.0" width="4.0"/>
  <edge id="W2C" from="W" to="C" numLanes="1" speed="3.0" width="4.0"/>
  <edge id="C2W" from="C" to="W" numLanes="1" speed="3.0" width="4.0"/>
</edges>
