<?xml version='1.0' encoding='utf-8'?>
<robot name="ur5e">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/base_link.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/base_link.stl" />
      </geometry>
    </collision>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="3.7" />
      <inertia ixx="0.0102675" iyy="0.0102675" izz="0.00666" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/shoulder_link.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/shoulder_link.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <origin xyz="0 0 0.163" rpy="0 0 0" />
    <parent link="base_link" />
    <child link="shoulder_link" />
    <axis xyz="0 0 1" />
    <limit lower="-6.28319" upper="6.28319" effort="150.0" velocity="3.14159" />
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0 0 0.2125" rpy="0 0 0" />
      <mass value="8.393" />
      <inertia ixx="0.133886" iyy="0.133886" izz="0.0151074" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/upper_arm_link.0.stl" />
      </geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/upper_arm_link.1.stl" />
      </geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/upper_arm_link.2.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/upper_arm_link.0.stl" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/upper_arm_link.1.stl" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/upper_arm_link.2.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <origin xyz="0 0.138 0" rpy="3.141592654 1.570796327 3.141592654" />
    <parent link="shoulder_link" />
    <child link="upper_arm_link" />
    <axis xyz="0 1 0" />
    <limit lower="-6.28319" upper="6.28319" effort="150.0" velocity="3.14159" />
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="0 0 0.196" rpy="0 0 0" />
      <mass value="2.275" />
      <inertia ixx="0.0311796" iyy="0.0311796" izz="0.004095" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/forearm_link.0.stl" />
      </geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/forearm_link.1.stl" />
      </geometry>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/forearm_link.2.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/forearm_link.0.stl" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/forearm_link.1.stl" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/forearm_link.2.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <origin xyz="0 -0.131 0.425" rpy="0 0 0" />
    <parent link="upper_arm_link" />
    <child link="forearm_link" />
    <axis xyz="0 1 0" />
    <limit lower="-3.14159" upper="3.14159" effort="150.0" velocity="3.14159" />
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0.127 0" rpy="0 0 0" />
      <mass value="1.219" />
      <inertia ixx="0.0025599" iyy="0.0025599" izz="0.0021942" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/wrist_1_link.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/wrist_1_link.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <origin xyz="0 0 0.392" rpy="3.141592654 1.570796327 3.141592654" />
    <parent link="forearm_link" />
    <child link="wrist_1_link" />
    <axis xyz="0 1 0" />
    <limit lower="-6.28319" upper="6.28319" effort="28.0" velocity="6.28319" />
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0" />
      <mass value="1.219" />
      <inertia ixx="0.0025599" iyy="0.0025599" izz="0.0021942" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/wrist_2_link.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/wrist_2_link.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <origin xyz="0 0.127 0" rpy="0 0 0" />
    <parent link="wrist_1_link" />
    <child link="wrist_2_link" />
    <axis xyz="0 0 1" />
    <limit lower="-6.28319" upper="6.28319" effort="28.0" velocity="6.28319" />
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0.0771683 0" rpy="0 0 1.570796946" />
      <mass value="0.1889" />
      <inertia ixx="0.000132134" iyy="9.90863e-05" izz="9.90863e-05" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/wrist_3_link.stl" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <mesh filename="collision/wrist_3_link.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <origin xyz="0 0 0.1" rpy="0 0 0" />
    <parent link="wrist_2_link" />
    <child link="wrist_3_link" />
    <axis xyz="0 1 0" />
    <limit lower="-6.28319" upper="6.28319" effort="28.0" velocity="6.28319" />
  </joint>
  <link name="tool0" />
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <origin xyz="0 0.098 0" rpy="-1.570494236 0 0" />
    <parent link="wrist_3_link" />
    <child link="tool0" />
  </joint>
</robot>