<!-- A generic lane drop: 1.6 km of three lanes, then 1.2 km of two. -->
<nodes>
    <node id="start" x="0.00" y="0.00" type="priority"/>
    <node id="drop" x="1600.00" y="0.00" type="priority"/>
    <node id="end" x="2800.00" y="0.00" type="priority"/>
</nodes>
