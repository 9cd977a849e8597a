<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-21T19:22:28.527826+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="lane_drop.nod.xml"/>
        <edge-files value="lane_drop.edg.xml"/>
        <connection-files value="lane_drop.con.xml"/>
    </input>

    <output>
        <output-file value="lane_drop.net.xml"/>
    </output>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,2800.00,9.60" origBoundary="0.00,0.00,2800.00,9.60" projParameter="!"/>

    <edge id=":drop_0" function="internal">
        <lane id=":drop_0_0" index="0" speed="27.78" length="8.00" width="3.20" shape="1596.00,1.60 1604.00,1.60"/>
        <lane id=":drop_0_1" index="1" speed="27.78" length="8.00" width="3.20" shape="1596.00,4.80 1604.00,4.80"/>
    </edge>

    <edge id="approach" from="start" to="drop" priority="-1" shape="0.00,9.60 1600.00,9.60">
        <lane id="approach_0" index="0" speed="27.78" length="1596.00" width="3.20" shape="0.00,1.60 1596.00,1.60"/>
        <lane id="approach_1" index="1" speed="27.78" length="1596.00" width="3.20" shape="0.00,4.80 1596.00,4.80"/>
        <lane id="approach_2" index="2" speed="27.78" length="1596.00" width="3.20" shape="0.00,8.00 1596.00,8.00"/>
    </edge>
    <edge id="merge" from="drop" to="end" priority="-1" shape="1600.00,6.40 2800.00,6.40">
        <lane id="merge_0" index="0" speed="27.78" length="1196.00" width="3.20" shape="1604.00,1.60 2800.00,1.60"/>
        <lane id="merge_1" index="1" speed="27.78" length="1196.00" width="3.20" shape="1604.00,4.80 2800.00,4.80"/>
    </edge>

    <junction id="drop" type="priority" x="1600.00" y="0.00" incLanes="approach_0 approach_1 approach_2" intLanes=":drop_0_0 :drop_0_1" shape="1604.00,6.40 1604.00,-0.00 1596.00,-0.00 1596.00,9.60 1599.03,8.77 1600.97,7.23 1602.21,6.64">
        <request index="0" response="00" foes="00" cont="0"/>
        <request index="1" response="00" foes="00" cont="0"/>
    </junction>
    <junction id="end" type="dead_end" x="2800.00" y="0.00" incLanes="merge_0 merge_1" intLanes="" shape="2800.00,-0.00 2800.00,6.40"/>
    <junction id="start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,9.60 0.00,-0.00"/>

    <connection from="approach" to="merge" fromLane="0" toLane="0" via=":drop_0_0" dir="s" state="M"/>
    <connection from="approach" to="merge" fromLane="1" toLane="1" via=":drop_0_1" dir="s" state="M"/>

    <connection from=":drop_0" to="merge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":drop_0" to="merge" fromLane="1" toLane="1" dir="s" state="M"/>

</net>
