<!-- The bin-picking cell: floor, a stand whose top is the robot base plane, and an open tray.
     BinArena resizes the stand, the tray floor and the walls from robots/<cell>/cell.json.
     Geom groups: 0 = collision, 1 = visual. -->
<mujoco model="bin_arena">
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1=".25 .26 .28" rgb2=".3 .31 .33" width="256" height="256"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="4 4" reflectance="0.0"/>
    <material name="tray_mat" rgba="0.62 0.64 0.68 1" specular="0.1" shininess="0.1"/>
    <material name="stand_mat" rgba="0.35 0.35 0.37 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 0" size="3 3 0.125" material="floor_mat" group="1" condim="3"/>
    <light name="key_light" pos="0.5 0.3 2.5" dir="0 -0.1 -1" directional="false" diffuse="0.7 0.7 0.7" specular="0.1 0.1 0.1" castshadow="false"/>
    <light name="fill_light" pos="0.2 -0.5 2.0" dir="0.1 0.2 -1" directional="false" diffuse="0.35 0.35 0.35" specular="0 0 0" castshadow="false"/>
    <body name="cell_stand" pos="0 0 0">
      <geom name="stand_col" type="box" pos="0.5 0 0.4" size="0.35 0.35 0.4" group="0" rgba="0.35 0.35 0.37 1"/>
      <geom name="stand_vis" type="box" pos="0.5 0 0.4" size="0.35 0.35 0.4" group="1" contype="0" conaffinity="0" material="stand_mat"/>
    </body>
    <body name="tray" pos="0.5 0 0.8">
      <geom name="tray_floor_col" type="box" pos="0 0 -0.005" size="0.21 0.16 0.005" group="0" friction="0.8 0.005 0.0001" rgba="0.62 0.64 0.68 1"/>
      <geom name="tray_floor_vis" type="box" pos="0 0 -0.005" size="0.21 0.16 0.005" group="1" contype="0" conaffinity="0" material="tray_mat"/>
      <geom name="tray_wall_px_col" type="box" pos="0.205 0 0.05" size="0.005 0.16 0.05" group="0" rgba="0.62 0.64 0.68 1"/>
      <geom name="tray_wall_px_vis" type="box" pos="0.205 0 0.05" size="0.005 0.16 0.05" group="1" contype="0" conaffinity="0" material="tray_mat"/>
      <geom name="tray_wall_nx_col" type="box" pos="-0.205 0 0.05" size="0.005 0.16 0.05" group="0" rgba="0.62 0.64 0.68 1"/>
      <geom name="tray_wall_nx_vis" type="box" pos="-0.205 0 0.05" size="0.005 0.16 0.05" group="1" contype="0" conaffinity="0" material="tray_mat"/>
      <geom name="tray_wall_py_col" type="box" pos="0 0.155 0.05" size="0.21 0.005 0.05" group="0" rgba="0.62 0.64 0.68 1"/>
      <geom name="tray_wall_py_vis" type="box" pos="0 0.155 0.05" size="0.21 0.005 0.05" group="1" contype="0" conaffinity="0" material="tray_mat"/>
      <geom name="tray_wall_ny_col" type="box" pos="0 -0.155 0.05" size="0.21 0.005 0.05" group="0" rgba="0.62 0.64 0.68 1"/>
      <geom name="tray_wall_ny_vis" type="box" pos="0 -0.155 0.05" size="0.21 0.005 0.05" group="1" contype="0" conaffinity="0" material="tray_mat"/>
    </body>
    <camera name="d415" mode="fixed" pos="0.5 0 1.55" xyaxes="1 0 0 0 1 0" fovy="42"/>
  </worldbody>
</mujoco>
