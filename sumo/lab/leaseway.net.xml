<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-18T12:27:55.200689+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/tmp/leaseway-lab-leaseway.nod.xml"/>
        <edge-files value="lab/crossroads.edg.xml"/>
    </input>

    <output>
        <output-file value="lab/leaseway.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <building_defaults>
        <default.junctions.radius value="0"/>
    </building_defaults>

    <tls_building>
        <tls.allred.time value="2"/>
        <tls.default-type value="static"/>
    </tls_building>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-22.50,-22.50,22.50,22.50" origBoundary="-22.50,-22.50,22.50,22.50" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="3.00" length="3.23" width="4.00" shape="-2.00,4.00 -2.12,3.12 -2.50,2.50 -3.12,2.12 -4.00,2.00"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" speed="3.00" length="8.00" width="4.00" shape="-2.00,4.00 -2.00,-4.00"/>
    </edge>
    <edge id=":C_2" function="internal">
        <lane id=":C_2_0" index="0" speed="3.00" length="3.95" width="4.00" shape="-2.00,4.00 -1.46,1.87 -0.43,0.45"/>
    </edge>
    <edge id=":C_12" function="internal">
        <lane id=":C_12_0" index="0" speed="3.00" length="5.22" width="4.00" shape="-0.43,0.45 -0.06,-0.06 1.87,-1.46 4.00,-2.00"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" speed="3.00" length="3.23" width="4.00" shape="4.00,2.00 3.12,2.12 2.50,2.50 2.12,3.12 2.00,4.00"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" speed="3.00" length="8.00" width="4.00" shape="4.00,2.00 -4.00,2.00"/>
    </edge>
    <edge id=":C_5" function="internal">
        <lane id=":C_5_0" index="0" speed="3.00" length="9.16" width="4.00" shape="4.00,2.00 1.87,1.46 -0.06,0.06 -1.46,-1.87 -2.00,-4.00"/>
    </edge>
    <edge id=":C_6" function="internal">
        <lane id=":C_6_0" index="0" speed="3.00" length="3.23" width="4.00" shape="2.00,-4.00 2.12,-3.12 2.50,-2.50 3.12,-2.12 4.00,-2.00"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" speed="3.00" length="8.00" width="4.00" shape="2.00,-4.00 2.00,4.00"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" speed="3.00" length="3.95" width="4.00" shape="2.00,-4.00 1.46,-1.87 0.43,-0.45"/>
    </edge>
    <edge id=":C_13" function="internal">
        <lane id=":C_13_0" index="0" speed="3.00" length="5.22" width="4.00" shape="0.43,-0.45 0.06,0.06 -1.87,1.46 -4.00,2.00"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" speed="3.00" length="3.23" width="4.00" shape="-4.00,-2.00 -3.12,-2.12 -2.50,-2.50 -2.12,-3.12 -2.00,-4.00"/>
    </edge>
    <edge id=":C_10" function="internal">
        <lane id=":C_10_0" index="0" speed="3.00" length="8.00" width="4.00" shape="-4.00,-2.00 4.00,-2.00"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" speed="3.00" length="9.16" width="4.00" shape="-4.00,-2.00 -1.87,-1.46 0.06,-0.06 1.46,1.87 2.00,4.00"/>
    </edge>

    <edge id="C2E" from="C" to="E" priority="-1">
        <lane id="C2E_0" index="0" speed="3.00" length="18.50" width="4.00" shape="4.00,-2.00 22.50,-2.00"/>
    </edge>
    <edge id="C2N" from="C" to="N" priority="-1">
        <lane id="C2N_0" index="0" speed="3.00" length="18.50" width="4.00" shape="2.00,4.00 2.00,22.50"/>
    </edge>
    <edge id="C2S" from="C" to="S" priority="-1">
        <lane id="C2S_0" index="0" speed="3.00" length="18.50" width="4.00" shape="-2.00,-4.00 -2.00,-22.50"/>
    </edge>
    <edge id="C2W" from="C" to="W" priority="-1">
        <lane id="C2W_0" index="0" speed="3.00" length="18.50" width="4.00" shape="-4.00,2.00 -22.50,2.00"/>
    </edge>
    <edge id="E2C" from="E" to="C" priority="-1">
        <lane id="E2C_0" index="0" speed="3.00" length="18.50" width="4.00" shape="22.50,2.00 4.00,2.00"/>
    </edge>
    <edge id="N2C" from="N" to="C" priority="-1">
        <lane id="N2C_0" index="0" speed="3.00" length="18.50" width="4.00" shape="-2.00,22.50 -2.00,4.00"/>
    </edge>
    <edge id="S2C" from="S" to="C" priority="-1">
        <lane id="S2C_0" index="0" speed="3.00" length="18.50" width="4.00" shape="2.00,-22.50 2.00,-4.00"/>
    </edge>
    <edge id="W2C" from="W" to="C" priority="-1">
        <lane id="W2C_0" index="0" speed="3.00" length="18.50" width="4.00" shape="-22.50,-2.00 -4.00,-2.00"/>
    </edge>

    <junction id="C" type="priority" x="0.00" y="0.00" incLanes="N2C_0 E2C_0 S2C_0 W2C_0" intLanes=":C_0_0 :C_1_0 :C_12_0 :C_3_0 :C_4_0 :C_5_0 :C_6_0 :C_7_0 :C_13_0 :C_9_0 :C_10_0 :C_11_0" shape="-4.00,4.00 4.00,4.00 4.00,-4.00 -4.00,-4.00" radius="0.00">
        <request index="0"  response="000000000000" foes="000100010000" cont="0"/>
        <request index="1"  response="000000000000" foes="111100110000" cont="0"/>
        <request index="2"  response="000011000000" foes="110011110000" cont="1"/>
        <request index="3"  response="000010000000" foes="100010000000" cont="0"/>
        <request index="4"  response="000110000111" foes="100110000111" cont="0"/>
        <request index="5"  response="011110000110" foes="011110000110" cont="0"/>
        <request index="6"  response="000000000000" foes="010000000100" cont="0"/>
        <request index="7"  response="000000000000" foes="110000111100" cont="0"/>
        <request index="8"  response="000000000011" foes="110000110011" cont="1"/>
        <request index="9"  response="000000000010" foes="000000100010" cont="0"/>
        <request index="10" response="000111000110" foes="000111100110" cont="0"/>
        <request index="11" response="000110011110" foes="000110011110" cont="0"/>
    </junction>
    <junction id="E" type="dead_end" x="22.50" y="0.00" incLanes="C2E_0" intLanes="" shape="22.50,0.00 22.50,-4.00 22.50,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="22.50" incLanes="C2N_0" intLanes="" shape="0.00,22.50 4.00,22.50 0.00,22.50"/>
    <junction id="S" type="dead_end" x="0.00" y="-22.50" incLanes="C2S_0" intLanes="" shape="0.00,-22.50 -4.00,-22.50 0.00,-22.50"/>
    <junction id="W" type="dead_end" x="-22.50" y="0.00" incLanes="C2W_0" intLanes="" shape="-22.50,0.00 -22.50,4.00 -22.50,0.00"/>

    <junction id=":C_12_0" type="internal" x="-0.43" y="0.45" incLanes=":C_2_0 :C_8_0 S2C_0" intLanes=":C_13_0 :C_4_0 :C_5_0 :C_6_0 :C_7_0 :C_8_0 :C_10_0 :C_11_0"/>
    <junction id=":C_13_0" type="internal" x="0.43" y="-0.45" incLanes=":C_8_0 N2C_0" intLanes=":C_0_0 :C_1_0 :C_2_0 :C_4_0 :C_5_0 :C_10_0 :C_11_0"/>

    <connection from="E2C" to="C2N" fromLane="0" toLane="0" via=":C_3_0" dir="r" state="m"/>
    <connection from="E2C" to="C2W" fromLane="0" toLane="0" via=":C_4_0" dir="s" state="m"/>
    <connection from="E2C" to="C2S" fromLane="0" toLane="0" via=":C_5_0" dir="l" state="m"/>
    <connection from="N2C" to="C2W" fromLane="0" toLane="0" via=":C_0_0" dir="r" state="M"/>
    <connection from="N2C" to="C2S" fromLane="0" toLane="0" via=":C_1_0" dir="s" state="M"/>
    <connection from="N2C" to="C2E" fromLane="0" toLane="0" via=":C_2_0" dir="l" state="m"/>
    <connection from="S2C" to="C2E" fromLane="0" toLane="0" via=":C_6_0" dir="r" state="M"/>
    <connection from="S2C" to="C2N" fromLane="0" toLane="0" via=":C_7_0" dir="s" state="M"/>
    <connection from="S2C" to="C2W" fromLane="0" toLane="0" via=":C_8_0" dir="l" state="m"/>
    <connection from="W2C" to="C2S" fromLane="0" toLane="0" via=":C_9_0" dir="r" state="m"/>
    <connection from="W2C" to="C2E" fromLane="0" toLane="0" via=":C_10_0" dir="s" state="m"/>
    <connection from="W2C" to="C2N" fromLane="0" toLane="0" via=":C_11_0" dir="l" state="m"/>

    <connection from=":C_0" to="C2W" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_1" to="C2S" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_2" to="C2E" fromLane="0" toLane="0" via=":C_12_0" dir="l" state="m"/>
    <connection from=":C_12" to="C2E" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_3" to="C2N" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_4" to="C2W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_5" to="C2S" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_6" to="C2E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_7" to="C2N" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_8" to="C2W" fromLane="0" toLane="0" via=":C_13_0" dir="l" state="m"/>
    <connection from=":C_13" to="C2W" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_9" to="C2S" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_10" to="C2E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_11" to="C2N" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
