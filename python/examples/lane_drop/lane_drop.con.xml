<!-- Lane i continues into lane i (0 = rightmost); lane 2, the leftmost, ends. -->
<connections>
    <connection from="approach" to="merge" fromLane="0" toLane="0"/>
    <connection from="approach" to="merge" fromLane="1" toLane="1"/>
</connections>
