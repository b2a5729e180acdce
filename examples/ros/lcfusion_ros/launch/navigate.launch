<!-- Navigate-and-interact mission on the robot (RosAria base):
       export ROS_PACKAGE_PATH=$PWD/examples/ros:$ROS_PACKAGE_PATH
       roslaunch lcfusion_ros navigate.launch goal_x:=5.0 goal_y:=5.2 goal_theta:=0.26
     Publishes geometry_msgs/Twist on /RosAria/cmd_vel; Ctrl-C (SIGINT) leaves the robot on
     a zero-velocity command. -->
<launch>
  <arg name="goal_x" default="5.0"/>
  <arg name="goal_y" default="5.2"/>
  <arg name="goal_theta" default="0.2618"/>
  <arg name="params" default="$(find lcfusion_ros)/config/pioneer.yaml"/>
  <arg name="labels" default="espresso"/>
  <arg name="dwell" default="10.0"/>

  <node pkg="lcfusion_ros" type="lcfusion_node" name="lcfusion" output="screen" required="true"
        args="navigate --goal $(arg goal_x) $(arg goal_y) $(arg goal_theta) --params $(arg params) --labels $(arg labels) --dwell $(arg dwell)">
    <!-- Safety first on a real robot: slower than the Pioneer's 1.2 m/s top speed. -->
    <rosparam ns="navigation/controller/limits">
      max_linear_mps: 0.5
      max_angular_radps: 1.5
    </rosparam>
  </node>
</launch>
