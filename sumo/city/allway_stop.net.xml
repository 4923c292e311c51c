<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-18T12:27:57.350976+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="/tmp/leaseway-city-allway_stop.nod.xml"/>
        <edge-files value="city/crossroads.edg.xml"/>
        <connection-files value="city/crossroads.con.xml"/>
    </input>

    <output>
        <output-file value="city/allway_stop.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <building_defaults>
        <default.junctions.radius value="4"/>
    </building_defaults>

    <tls_building>
        <tls.allred.time value="2"/>
        <tls.default-type value="static"/>
    </tls_building>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <pedestrian>
        <walkingareas value="true"/>
    </pedestrian>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" walkingareas="true" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-156.40,-156.40,156.40,156.40" origBoundary="-156.40,-156.40,156.40,156.40" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" disallow="pedestrian" speed="6.51" length="9.03" width="3.20" shape="-4.80,10.40 -5.15,7.95 -6.20,6.20 -7.95,5.15 -10.40,4.80"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="-4.80,10.40 -4.80,-10.40"/>
        <lane id=":C_1_1" index="1" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="-1.60,10.40 -1.60,-10.40"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" disallow="pedestrian" speed="9.26" length="19.35" width="3.20" shape="-1.60,10.40 -0.85,5.15 1.40,1.40 5.15,-0.85 10.40,-1.60"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" disallow="pedestrian" speed="6.51" length="9.03" width="3.20" shape="10.40,4.80 7.95,5.15 6.20,6.20 5.15,7.95 4.80,10.40"/>
    </edge>
    <edge id=":C_5" function="internal">
        <lane id=":C_5_0" index="0" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="10.40,4.80 -10.40,4.80"/>
        <lane id=":C_5_1" index="1" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="10.40,1.60 -10.40,1.60"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" disallow="pedestrian" speed="9.26" length="19.35" width="3.20" shape="10.40,1.60 5.15,0.85 1.40,-1.40 -0.85,-5.15 -1.60,-10.40"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" disallow="pedestrian" speed="6.51" length="9.03" width="3.20" shape="4.80,-10.40 5.15,-7.95 6.20,-6.20 7.95,-5.15 10.40,-4.80"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="4.80,-10.40 4.80,10.40"/>
        <lane id=":C_9_1" index="1" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="1.60,-10.40 1.60,10.40"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" disallow="pedestrian" speed="9.26" length="19.35" width="3.20" shape="1.60,-10.40 0.85,-5.15 -1.40,-1.40 -5.15,0.85 -10.40,1.60"/>
    </edge>
    <edge id=":C_12" function="internal">
        <lane id=":C_12_0" index="0" disallow="pedestrian" speed="6.51" length="9.03" width="3.20" shape="-10.40,-4.80 -7.95,-5.15 -6.20,-6.20 -5.15,-7.95 -4.80,-10.40"/>
    </edge>
    <edge id=":C_13" function="internal">
        <lane id=":C_13_0" index="0" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="-10.40,-4.80 10.40,-4.80"/>
        <lane id=":C_13_1" index="1" disallow="pedestrian" speed="13.89" length="20.80" width="3.20" shape="-10.40,-1.60 10.40,-1.60"/>
    </edge>
    <edge id=":C_15" function="internal">
        <lane id=":C_15_0" index="0" disallow="pedestrian" speed="9.26" length="19.35" width="3.20" shape="-10.40,-1.60 -5.15,-0.85 -1.40,1.40 0.85,5.15 1.60,10.40"/>
    </edge>
    <edge id=":C_c0" function="crossing" crossingEdges="C2N N2C">
        <lane id=":C_c0_0" index="0" allow="pedestrian" speed="2.78" length="12.80" width="4.00" shape="6.40,8.40 -6.40,8.40" outlineShape="6.50,10.40 -6.50,10.40 -6.51,9.18 -6.84,8.18 -7.40,7.40 -8.18,6.84 -8.51,6.73 -6.40,6.40 6.40,6.40 8.51,6.73 8.18,6.84 7.40,7.40 6.84,8.18 6.51,9.18"/>
    </edge>
    <edge id=":C_c1" function="crossing" crossingEdges="C2E E2C">
        <lane id=":C_c1_0" index="0" allow="pedestrian" speed="2.78" length="12.80" width="4.00" shape="8.40,-6.40 8.40,6.40" outlineShape="10.40,-6.50 10.40,6.50 9.18,6.51 8.18,6.84 7.40,7.40 6.84,8.18 6.73,8.51 6.40,6.40 6.40,-6.40 6.73,-8.51 6.84,-8.18 7.40,-7.40 8.18,-6.84 9.18,-6.51"/>
    </edge>
    <edge id=":C_c2" function="crossing" crossingEdges="C2S S2C">
        <lane id=":C_c2_0" index="0" allow="pedestrian" speed="2.78" length="12.80" width="4.00" shape="-6.40,-8.40 6.40,-8.40" outlineShape="-6.50,-10.40 6.50,-10.40 6.51,-9.18 6.84,-8.18 7.40,-7.40 8.18,-6.84 8.51,-6.73 6.40,-6.40 -6.40,-6.40 -8.51,-6.73 -8.18,-6.84 -7.40,-7.40 -6.84,-8.18 -6.51,-9.18"/>
    </edge>
    <edge id=":C_c3" function="crossing" crossingEdges="C2W W2C">
        <lane id=":C_c3_0" index="0" allow="pedestrian" speed="2.78" length="12.80" width="4.00" shape="-8.40,6.40 -8.40,-6.40" outlineShape="-10.40,6.50 -10.40,-6.50 -9.18,-6.51 -8.18,-6.84 -7.40,-7.40 -6.84,-8.18 -6.73,-8.51 -6.40,-6.40 -6.40,6.40 -6.73,8.51 -6.84,8.18 -7.40,7.40 -8.18,6.84 -9.18,6.51"/>
    </edge>
    <edge id=":C_w0" function="walkingarea">
        <lane id=":C_w0_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="-10.40,6.40 -10.40,8.40 -8.40,10.40 -6.40,10.40 -6.51,9.18 -6.84,8.18 -7.40,7.40 -8.18,6.84 -9.18,6.51"/>
    </edge>
    <edge id=":C_w1" function="walkingarea">
        <lane id=":C_w1_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="6.40,10.40 8.40,10.40 10.40,8.40 10.40,6.40 9.18,6.51 8.18,6.84 7.40,7.40 6.84,8.18 6.51,9.18"/>
    </edge>
    <edge id=":C_w2" function="walkingarea">
        <lane id=":C_w2_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="10.40,-6.40 10.40,-8.40 8.40,-10.40 6.40,-10.40 6.51,-9.18 6.84,-8.18 7.40,-7.40 8.18,-6.84 9.18,-6.51"/>
    </edge>
    <edge id=":C_w3" function="walkingarea">
        <lane id=":C_w3_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="-6.40,-10.40 -8.40,-10.40 -10.40,-8.40 -10.40,-6.40 -9.18,-6.51 -8.18,-6.84 -7.40,-7.40 -6.84,-8.18 -6.51,-9.18"/>
    </edge>
    <edge id=":E_w0" function="walkingarea">
        <lane id=":E_w0_0" index="0" allow="pedestrian" speed="2.78" length="14.80" width="2.00" shape="156.40,6.40 156.40,8.40 156.40,-8.40 156.40,-6.40"/>
    </edge>
    <edge id=":N_w0" function="walkingarea">
        <lane id=":N_w0_0" index="0" allow="pedestrian" speed="2.78" length="14.80" width="2.00" shape="-6.40,156.40 -8.40,156.40 8.40,156.40 6.40,156.40"/>
    </edge>
    <edge id=":S_w0" function="walkingarea">
        <lane id=":S_w0_0" index="0" allow="pedestrian" speed="2.78" length="14.80" width="2.00" shape="6.40,-156.40 8.40,-156.40 -8.40,-156.40 -6.40,-156.40"/>
    </edge>
    <edge id=":W_w0" function="walkingarea">
        <lane id=":W_w0_0" index="0" allow="pedestrian" speed="2.78" length="14.80" width="2.00" shape="-156.40,-6.40 -156.40,-8.40 -156.40,8.40 -156.40,6.40"/>
    </edge>

    <edge id="C2E" from="C" to="E" priority="-1">
        <lane id="C2E_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="10.40,-7.40 156.40,-7.40"/>
        <lane id="C2E_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="10.40,-4.80 156.40,-4.80"/>
        <lane id="C2E_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="10.40,-1.60 156.40,-1.60"/>
    </edge>
    <edge id="C2N" from="C" to="N" priority="-1">
        <lane id="C2N_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="7.40,10.40 7.40,156.40"/>
        <lane id="C2N_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="4.80,10.40 4.80,156.40"/>
        <lane id="C2N_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="1.60,10.40 1.60,156.40"/>
    </edge>
    <edge id="C2S" from="C" to="S" priority="-1">
        <lane id="C2S_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="-7.40,-10.40 -7.40,-156.40"/>
        <lane id="C2S_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-4.80,-10.40 -4.80,-156.40"/>
        <lane id="C2S_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-1.60,-10.40 -1.60,-156.40"/>
    </edge>
    <edge id="C2W" from="C" to="W" priority="-1">
        <lane id="C2W_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="-10.40,7.40 -156.40,7.40"/>
        <lane id="C2W_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-10.40,4.80 -156.40,4.80"/>
        <lane id="C2W_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-10.40,1.60 -156.40,1.60"/>
    </edge>
    <edge id="E2C" from="E" to="C" priority="-1">
        <lane id="E2C_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="156.40,7.40 10.40,7.40"/>
        <lane id="E2C_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="156.40,4.80 10.40,4.80"/>
        <lane id="E2C_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="156.40,1.60 10.40,1.60"/>
    </edge>
    <edge id="N2C" from="N" to="C" priority="-1">
        <lane id="N2C_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="-7.40,156.40 -7.40,10.40"/>
        <lane id="N2C_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-4.80,156.40 -4.80,10.40"/>
        <lane id="N2C_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-1.60,156.40 -1.60,10.40"/>
    </edge>
    <edge id="S2C" from="S" to="C" priority="-1">
        <lane id="S2C_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="7.40,-156.40 7.40,-10.40"/>
        <lane id="S2C_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="4.80,-156.40 4.80,-10.40"/>
        <lane id="S2C_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="1.60,-156.40 1.60,-10.40"/>
    </edge>
    <edge id="W2C" from="W" to="C" priority="-1">
        <lane id="W2C_0" index="0" allow="pedestrian" speed="13.89" length="146.00" width="2.00" shape="-156.40,-7.40 -10.40,-7.40"/>
        <lane id="W2C_1" index="1" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-156.40,-4.80 -10.40,-4.80"/>
        <lane id="W2C_2" index="2" disallow="pedestrian" speed="13.89" length="146.00" width="3.20" shape="-156.40,-1.60 -10.40,-1.60"/>
    </edge>

    <junction id="C" type="allway_stop" x="0.00" y="0.00" incLanes="N2C_0 N2C_1 N2C_2 E2C_0 E2C_1 E2C_2 S2C_0 S2C_1 S2C_2 W2C_0 W2C_1 W2C_2 :C_w1_0 :C_w2_0 :C_w3_0 :C_w0_0" intLanes=":C_0_0 :C_1_0 :C_1_1 :C_3_0 :C_4_0 :C_5_0 :C_5_1 :C_7_0 :C_8_0 :C_9_0 :C_9_1 :C_11_0 :C_12_0 :C_13_0 :C_13_1 :C_15_0 :C_c0_0 :C_c1_0 :C_c2_0 :C_c3_0" shape="-8.40,10.40 8.40,10.40 8.62,9.29 8.90,8.90 9.29,8.62 9.79,8.46 10.40,8.40 10.40,-8.40 9.29,-8.62 8.90,-8.90 8.62,-9.29 8.46,-9.79 8.40,-10.40 -8.40,-10.40 -8.62,-9.29 -8.90,-8.90 -9.29,-8.62 -9.79,-8.46 -10.40,-8.40 -10.40,8.40 -9.29,8.62 -8.90,8.90 -8.62,9.29 -8.46,9.79" radius="2.00">
        <request index="0"  response="10010000000001100000" foes="10010000000001100000" cont="0"/>
        <request index="1"  response="01011111100011100000" foes="01011111100011100000" cont="0"/>
        <request index="2"  response="01011111100011100000" foes="01011111100011100000" cont="0"/>
        <request index="3"  response="00111110011011100000" foes="00111110011011100000" cont="0"/>
        <request index="4"  response="00110000011000000000" foes="00110000011000000000" cont="0"/>
        <request index="5"  response="10101000111000001111" foes="10101000111000001111" cont="0"/>
        <request index="6"  response="10101000111000001111" foes="10101000111000001111" cont="0"/>
        <request index="7"  response="01100110111000001110" foes="01100110111000001110" cont="0"/>
        <request index="8"  response="01100110000000000000" foes="01100110000000000000" cont="0"/>
        <request index="9"  response="01011110000011111000" foes="01011110000011111000" cont="0"/>
        <request index="10" response="01011110000011111000" foes="01011110000011111000" cont="0"/>
        <request index="11" response="11001110000011100110" foes="11001110000011100110" cont="0"/>
        <request index="12" response="11000000000000000110" foes="11000000000000000110" cont="0"/>
        <request index="13" response="10100000111110001110" foes="10100000111110001110" cont="0"/>
        <request index="14" response="10100000111110001110" foes="10100000111110001110" cont="0"/>
        <request index="15" response="10010000111001101110" foes="10010000111001101110" cont="0"/>
        <request index="16" response="00000000000000000000" foes="00001000011000011111" cont="0"/>
        <request index="17" response="00000000000000000000" foes="00000110000111111000" cont="0"/>
        <request index="18" response="00000000000000000000" foes="00000001111110000110" cont="0"/>
        <request index="19" response="00000000000000000000" foes="00001111100001100001" cont="0"/>
    </junction>
    <junction id="E" type="dead_end" x="156.40" y="0.00" incLanes="C2E_0 C2E_1 C2E_2" intLanes="" shape="156.40,0.00 156.40,-8.40 156.40,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="156.40" incLanes="C2N_0 C2N_1 C2N_2" intLanes="" shape="0.00,156.40 8.40,156.40 0.00,156.40"/>
    <junction id="S" type="dead_end" x="0.00" y="-156.40" incLanes="C2S_0 C2S_1 C2S_2" intLanes="" shape="0.00,-156.40 -8.40,-156.40 0.00,-156.40"/>
    <junction id="W" type="dead_end" x="-156.40" y="0.00" incLanes="C2W_0 C2W_1 C2W_2" intLanes="" shape="-156.40,0.00 -156.40,8.40 -156.40,0.00"/>

    <connection from="E2C" to="C2N" fromLane="1" toLane="1" via=":C_4_0" dir="r" state="w"/>
    <connection from="E2C" to="C2W" fromLane="1" toLane="1" via=":C_5_0" dir="s" state="w"/>
    <connection from="E2C" to="C2W" fromLane="2" toLane="2" via=":C_5_1" dir="s" state="w"/>
    <connection from="E2C" to="C2S" fromLane="2" toLane="2" via=":C_7_0" dir="l" state="w"/>
    <connection from="N2C" to="C2W" fromLane="1" toLane="1" via=":C_0_0" dir="r" state="w"/>
    <connection from="N2C" to="C2S" fromLane="1" toLane="1" via=":C_1_0" dir="s" state="w"/>
    <connection from="N2C" to="C2S" fromLane="2" toLane="2" via=":C_1_1" dir="s" state="w"/>
    <connection from="N2C" to="C2E" fromLane="2" toLane="2" via=":C_3_0" dir="l" state="w"/>
    <connection from="S2C" to="C2E" fromLane="1" toLane="1" via=":C_8_0" dir="r" state="w"/>
    <connection from="S2C" to="C2N" fromLane="1" toLane="1" via=":C_9_0" dir="s" state="w"/>
    <connection from="S2C" to="C2N" fromLane="2" toLane="2" via=":C_9_1" dir="s" state="w"/>
    <connection from="S2C" to="C2W" fromLane="2" toLane="2" via=":C_11_0" dir="l" state="w"/>
    <connection from="W2C" to="C2S" fromLane="1" toLane="1" via=":C_12_0" dir="r" state="w"/>
    <connection from="W2C" to="C2E" fromLane="1" toLane="1" via=":C_13_0" dir="s" state="w"/>
    <connection from="W2C" to="C2E" fromLane="2" toLane="2" via=":C_13_1" dir="s" state="w"/>
    <connection from="W2C" to="C2N" fromLane="2" toLane="2" via=":C_15_0" dir="l" state="w"/>

    <connection from=":C_0" to="C2W" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_1" to="C2S" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_1" to="C2S" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":C_3" to="C2E" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":C_4" to="C2N" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_5" to="C2W" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_5" to="C2W" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":C_7" to="C2S" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":C_8" to="C2E" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_9" to="C2N" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_9" to="C2N" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":C_11" to="C2W" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":C_12" to="C2S" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_13" to="C2E" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_13" to="C2E" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":C_15" to="C2N" fromLane="0" toLane="2" dir="l" state="M"/>

    <connection from=":C_c0" to=":C_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_c1" to=":C_w1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_c2" to=":C_w2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_c3" to=":C_w3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w0" to=":C_c3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w0" to="C2W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="N2C" to=":C_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w1" to=":C_c0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w1" to="C2N" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="E2C" to=":C_w1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w2" to=":C_c1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w2" to="C2E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="S2C" to=":C_w2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w3" to=":C_c2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w3" to="C2S" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="W2C" to=":C_w3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":E_w0" to="E2C" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="C2E" to=":E_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":N_w0" to="N2C" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="C2N" to=":N_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":S_w0" to="S2C" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="C2S" to=":S_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":W_w0" to="W2C" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="C2W" to=":W_w0" fromLane="0" toLane="0" dir="s" state="M"/>
</net>
