<?xml version="1.0"?>
<!-- Efort ER3A-C60 kinematic model for drfctl.
     Joint limits: eq. (8) of Faroni et al., UR 2020 (manufacturer datasheet).
     Link lengths are a model of the robot class (see profiles/er3a-c60.toml):
     d1=0.4 a1=0.03 a2=0.27 a3=0.025 d4=0.29 d6=0.07 m. Masses are rough (27 kg total) and unused by drfctl. -->
<robot name="er3a_c60">
  <link name="base_link"><inertial><origin xyz="0 0 0.05"/><mass value="3.0"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="link_1"><inertial><origin xyz="0 0 0.15"/><mass value="8.0"/><inertia ixx="0.0500" ixy="0" ixz="0" iyy="0.0500" iyz="0" izz="0.0500"/></inertial></link>
  <joint name="joint_1" type="revolute"><parent link="base_link"/><child link="link_1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.91" upper="2.91" velocity="4.0" effort="200"/></joint>
  <link name="link_2"><inertial><origin xyz="0 0 0.13"/><mass value="7.0"/><inertia ixx="0.0438" ixy="0" ixz="0" iyy="0.0438" iyz="0" izz="0.0438"/></inertial></link>
  <joint name="joint_2" type="revolute"><parent link="link_1"/><child link="link_2"/><origin xyz="0.03 0 0.4" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.26" upper="1.57" velocity="4.0" effort="200"/></joint>
  <link name="link_3"><inertial><origin xyz="0.12 0 0.02"/><mass value="4.0"/><inertia ixx="0.0250" ixy="0" ixz="0" iyy="0.0250" iyz="0" izz="0.0250"/></inertial></link>
  <joint name="joint_3" type="revolute"><parent link="link_2"/><child link="link_3"/><origin xyz="0 0 0.27" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.23" upper="1.76" velocity="4.3" effort="100"/></joint>
  <link name="link_4"><inertial><origin xyz="0 0 0"/><mass value="3.0"/><inertia ixx="0.0188" ixy="0" ixz="0" iyy="0.0188" iyz="0" izz="0.0188"/></inertial></link>
  <joint name="joint_4" type="revolute"><parent link="link_3"/><child link="link_4"/><origin xyz="0.29 0 0.025" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-3.14" upper="3.14" velocity="5.5" effort="30"/></joint>
  <link name="link_5"><inertial><origin xyz="0 0 0"/><mass value="1.5"/><inertia ixx="0.0094" ixy="0" ixz="0" iyy="0.0094" iyz="0" izz="0.0094"/></inertial></link>
  <joint name="joint_5" type="revolute"><parent link="link_4"/><child link="link_5"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.97" upper="1.97" velocity="5.5" effort="30"/></joint>
  <link name="link_6"><inertial><origin xyz="0.05 0 0"/><mass value="0.5"/><inertia ixx="0.0031" ixy="0" ixz="0" iyy="0.0031" iyz="0" izz="0.0031"/></inertial></link>
  <joint name="joint_6" type="revolute"><parent link="link_5"/><child link="link_6"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-6.28" upper="6.28" velocity="7.3" effort="20"/></joint>
  <link name="tool0"/>
  <!-- flange frame: z along the approach direction (link_6 x) -->
  <joint name="flange" type="fixed"><parent link="link_6"/><child link="tool0"/><origin xyz="0.07 0 0" rpy="0 1.5707963267948966 0"/></joint>
</robot>
