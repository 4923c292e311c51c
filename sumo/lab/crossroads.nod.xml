<!-- The QCar mat at scale 10: centre C, arms 18.5 m from the 8 m box (mat: 1.85 m, 0.8 m). -->
<nodes>
  <node id="C" x="0" y="0" type="JUNCTION_TYPE"/>
  <node id="S" x="0" y="-22.5" type="dead_end"/>
  <node id="N" x="0" y="22.5" type="dead_end"/>
  <node id="E" x="22.5" y="0" type="dead_end"/>
  <node id="W" x="-22.5" y="0" type="dead_end"/>
</nodes>
