<!-- Zebra crossings on all four arms: pedestrians have priority over turning and
     through traffic (SUMO otherwise makes them wait for a gap at an uncontrolled
     junction, and a car waiting for its lease beside the crossing would block them). -->
<connections>
  <crossing node="C" edges="S2C C2S" priority="true" width="4"/>
  <crossing node="C" edges="E2C C2E" priority="true" width="4"/>
  <crossing node="C" edges="N2C C2N" priority="true" width="4"/>
  <crossing node="C" edges="W2C C2W" priority="true" width="4"/>
</connections>
