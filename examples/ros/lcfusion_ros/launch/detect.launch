<!-- Live detection on the robot:
       export ROS_PACKAGE_PATH=$PWD/examples/ros:$ROS_PACKAGE_PATH
       roslaunch lcfusion_ros detect.launch
     Publishes /lcfusion/detections (std_msgs/String JSON), /lcfusion/markers and
     /lcfusion/image_annotated. -->
<launch>
  <arg name="params" default="$(find lcfusion_ros)/config/pioneer.yaml"/>
  <arg name="model" default="efficientnet_lite0"/>
  <arg name="scan" default="/scan"/>

  <node pkg="lcfusion_ros" type="lcfusion_node" name="lcfusion" output="screen" required="true"
        args="detect --params $(arg params) --model $(arg model)">
    <!-- Private parameters override the YAML file, key for key. -->
    <param name="ros/topics/scan" value="$(arg scan)"/>
  </node>
</launch>
