<!-- A city crossroads: centre C, arms 150 m from the 12.8 m box plus its 4 m crossings. -->
<nodes>
  <node id="C" x="0" y="0" type="JUNCTION_TYPE"/>
  <node id="S" x="0" y="-156.4" type="dead_end"/>
  <node id="N" x="0" y="156.4" type="dead_end"/>
  <node id="E" x="156.4" y="0" type="dead_end"/>
  <node id="W" x="-156.4" y="0" type="dead_end"/>
</nodes>
