<!-- 100 km/h. Each edge's line is its left border (spreadType="right"),
     drawn lanes x 3.2 m above y = 0, so both edges align on their right
     side: the two right lanes run straight through and the left lane ends. -->
<edges>
    <edge id="approach" from="start" to="drop" numLanes="3" speed="27.78" width="3.20" spreadType="right" shape="0.00,9.60 1600.00,9.60"/>
    <edge id="merge" from="drop" to="end" numLanes="2" speed="27.78" width="3.20" spreadType="right" shape="1600.00,6.40 2800.00,6.40"/>
</edges>
