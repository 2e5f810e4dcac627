<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler layout of a csea-run recording (config/layouts/README.md): File > Load layout,
     then load run.mcap (topic names as csea-run records them, without a namespace). -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab containers="1" tab_name="knee">
   <Container>
   <DockSplitter orientation="|" sizes="0.500000;0.500000" count="2">
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="knee tracking (rad)">
      <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/joint_states/knee/position" color="#1f77b4"/>
       <curve name="/reference/knee_angle" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="tracking errors (rad)">
      <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/controller_state/knee_error" color="#1f77b4"/>
       <curve name="/controller_state/actuator_error" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="FSM and brake">
      <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/controller_state/fsm_state" color="#1f77b4"/>
       <curve name="/actuator_command/brake_engage" color="#d62728"/>
       <curve name="/controller_state/brake_engaged" color="#1ac938"/>
       <curve name="/gait_phase/phase" color="#ff7f0e"/>
      </plot>
     </DockArea>
    </DockSplitter>
    <DockSplitter orientation="-" sizes="0.333333;0.333333;0.333333" count="3">
     <DockArea name="actuator tracking (rad)">
      <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/joint_states/actuator/position" color="#1f77b4"/>
       <curve name="/reference/actuator_angle" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="torques (N m)">
      <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/joint_states/knee/effort" color="#1f77b4"/>
       <curve name="/joint_states/actuator/effort" color="#d62728"/>
       <curve name="/actuator_command/motor_torque" color="#1ac938"/>
       <curve name="/reference/knee_torque" color="#ff7f0e"/>
      </plot>
     </DockArea>
     <DockArea name="power (W) and fault code">
      <plot mode="TimeSeries" flip_x="false" flip_y="false" style="Lines">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/controller_state/electrical_power" color="#1f77b4"/>
       <curve name="/controller_state/mechanical_power" color="#d62728"/>
       <curve name="/controller_state/fault_code" color="#1ac938"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
 </Plugins>
 <previouslyLoaded_Datafiles/>
 <customMathEquations/>
 <snippets/>
</root>
