<mujoco model="cassie_full">
  <compiler angle="radian" meshdir="meshes"/>

  <option timestep="0.0005" solver="PGS" iterations="50"/>

  <size nkey="1" nuser_geom="1" nuser_actuator="1" nuser_sensor="1"/>

  <visual>
    <map znear="0.05"/>
  </visual>

  <default>
    <joint limited="true"/>
    <geom contype="0" conaffinity="0" condim="1" solref="0.005"/>

    <equality solref="0.005"/>
    <general ctrllimited="true"/>
    <default class="cassie">
      <geom material="cassie"/>
    </default>
    <default class="collision">
      <geom contype="1" material="collision" user="2"/>
      <default class="collision-left">
        <geom contype="2" conaffinity="4" user="2"/>
      </default>
      <default class="collision-right">
        <geom contype="4" conaffinity="2" user="2"/>
      </default>
    </default>
    <default class="obstacle">
      <geom contype="8" conaffinity="15" condim="3" material="obstacle" user="1"/>
    </default>
  </default>

  <asset>
    <texture type="skybox" colorspace="auto" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0 0 0" width="128" height="768"/>
    <texture type="2d" colorspace="auto" name="plane" builtin="checker" rgb1="0.2 0.2 0.2" rgb2="0.3 0.3 0.3" width="512" height="512"/>
    <material name="plane" texture="plane" texuniform="true"/>
    <material name="cassie" rgba="0.9 0.5 0.1 1"/>
    <material name="collision" rgba="0.1 0.5 0.9 0"/>
    <material name="obstacle" rgba="0.2 0.6 0.2 1"/>
    <mesh name="cassie-pelvis" content_type="model/stl" file="pelvis.stl"/>
    <mesh name="left-hip-roll" content_type="model/stl" file="hip-roll.stl"/>
    <mesh name="left-hip-yaw" content_type="model/stl" file="hip-yaw.stl"/>
    <mesh name="left-hip-pitch" content_type="model/stl" file="hip-pitch.stl"/>
    <mesh name="left-achilles-rod" content_type="model/stl" file="achilles-rod.stl"/>
    <mesh name="left-knee" content_type="model/stl" file="knee.stl"/>
    <mesh name="left-knee-spring" content_type="model/stl" file="knee-spring.stl"/>
    <mesh name="left-shin" content_type="model/stl" file="shin.stl"/>
    <mesh name="left-tarsus" content_type="model/stl" file="tarsus.stl"/>
    <mesh name="left-heel-spring" content_type="model/stl" file="heel-spring.stl"/>
    <mesh name="left-foot-crank" content_type="model/stl" file="foot-crank.stl"/>
    <mesh name="left-plantar-rod" content_type="model/stl" file="plantar-rod.stl"/>
    <mesh name="left-foot" content_type="model/stl" file="foot.stl"/>
    <mesh name="right-hip-roll" content_type="model/stl" file="hip-roll.stl" scale="1 -1 1"/>
    <mesh name="right-hip-yaw" content_type="model/stl" file="hip-yaw.stl" scale="1 -1 1"/>
    <mesh name="right-hip-pitch" content_type="model/stl" file="hip-pitch.stl" scale="1 1 -1"/>
    <mesh name="right-achilles-rod" content_type="model/stl" file="achilles-rod.stl" scale="1 1 -1"/>
    <mesh name="right-knee" content_type="model/stl" file="knee.stl" scale="1 1 -1"/>
    <mesh name="right-knee-spring" content_type="model/stl" file="knee-spring.stl" scale="1 1 -1"/>
    <mesh name="right-shin" content_type="model/stl" file="shin.stl" scale="1 1 -1"/>
    <mesh name="right-tarsus" content_type="model/stl" file="tarsus.stl" scale="1 1 -1"/>
    <mesh name="right-heel-spring" content_type="model/stl" file="heel-spring.stl" scale="1 1 -1"/>
    <mesh name="right-foot-crank" content_type="model/stl" file="foot-crank.stl" scale="1 1 -1"/>
    <mesh name="right-plantar-rod" content_type="model/stl" file="plantar-rod.stl" scale="1 1 -1"/>
    <mesh name="right-foot" content_type="model/stl" file="foot.stl" scale="1 1 -1"/>
  </asset>

  <worldbody>
    <geom name="floor" size="100 10 0.125" pos="0.001 0 0" type="plane" conaffinity="15" condim="3" material="plane"/>
    <light pos="0 0 5" mode="trackcom"/>
    <light pos="0 0 3" diffuse="0.2 0.2 0.2" specular="0 0 0" type="directional"/>
    <body name="cassie-pelvis" childclass="cassie" pos="0 0 1.01">
      <inertial pos="0.05066 0.000346 0.02841" quat="0.41355 0.418369 -0.574939 0.568674" mass="10.33" diaginertia="0.0863165 0.0857691 0.0492174"/>
      <joint type="slide" axis="1 0 0" limited="false"/>
      <joint type="slide" axis="0 1 0" limited="false"/>
      <joint type="slide" ref="1.01" limited="false"/>
      <joint type="ball" limited="false"/>
      <geom quat="1 0 0 0" type="mesh" mesh="cassie-pelvis"/>
      <geom class="collision" size="0.15" pos="0.02 0 0.02" group="1"/>
      <site name="imu" size="0.01" pos="0.03155 0 -0.07996"/>
      <site name="range1" size="0.005 0.0125004" pos="0.01226 0 -0.10244" quat="0.773044 0 -0.634353 0" type="cylinder"/>
      <site name="range2" size="0.005 0.0112259" pos="0.010155 0 -0.104785" quat="0.844467 0 -0.535608 0" type="cylinder"/>
      <site name="range3" size="0.005 0.0125016" pos="0.010395 0 -0.106945" quat="0.88191 0 -0.471418 0" type="cylinder"/>
      <site name="range4" size="0.005 0.0125016" pos="0.00884 0 -0.10884" quat="0.92388 0 -0.382683 0" type="cylinder"/>
      <site name="range5" size="0.005 0.0125016" pos="0.006945 0 -0.110395" quat="0.956947 0 -0.290262 0" type="cylinder"/>
      <site name="range6" size="0.005 0.0125019" pos="0.004785 0 -0.11155" quat="0.980779 0 -0.195121 0" type="cylinder"/>
      <camera name="track" quat="0.850651 0.525731 0 0" pos="0 -3 1" mode="track"/>
      <body name="left-hip-roll" pos="0.021 0.135 0" quat="0.707107 0 0.707107 0">
        <inertial pos="-0.01793 0.0001 -0.04428" quat="0.973759 -0.00445531 0.226405 -0.0226678" mass="1.82" diaginertia="0.00384401 0.0037929 0.0017221"/>
        <joint name="left-hip-roll" range="-0.261799 0.392699" armature="0.038125" damping="1"/>
        <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-hip-roll"/>
        <body name="left-hip-yaw" pos="0 0 -0.07" quat="0.707107 0 -0.707107 0">
          <inertial pos="0 -1e-05 -0.034277" quat="0.707067 -5.92565e-05 -4.94808e-05 0.707146" mass="1.171" diaginertia="0.002803 0.002443 0.000842"/>
          <joint name="left-hip-yaw" range="-0.392699 0.392699" armature="0.038125" damping="1"/>
          <geom quat="1 0 0 0" type="mesh" mesh="left-hip-yaw"/>
          <body name="left-hip-pitch" pos="0 0 -0.09" quat="-0.5 -0.5 -0.5 0.5">
            <inertial pos="0.05946 5e-05 -0.03581" quat="0.00152796 0.70597 0.0115345 0.708146" mass="5.52" diaginertia="0.0302574 0.0297176 0.010894"/>
            <joint name="left-hip-pitch" range="-0.872665 1.39626" armature="0.09344" damping="1"/>
            <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-hip-pitch"/>
            <geom class="collision" size="0.08 0.0600422" pos="0.06 0 -0.03775" quat="0.693731 0 -0.720234 0" type="capsule" group="1"/>
            <body name="left-achilles-rod" pos="0 0 0.045" quat="0.946514 -0.0145065 0.042981 -0.319458">
              <inertial pos="0.24719 0 0" quat="-2.90192e-06 0.707106 2.99688e-06 0.707108" mass="0.1567" diaginertia="0.004488 0.004487 3.754e-06"/>
              <joint name="left-achilles-rod" type="ball" damping="0.01" limited="false"/>
              <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-achilles-rod"/>
            </body>
            <body name="left-knee" pos="0.12 0 0.0045" quat="0.92388 0 0 -0.382683">
              <inertial pos="0.023 0.03207 -0.002181" quat="0.605859 0.340689 -0.638782 0.329883" mass="0.7578" diaginertia="0.00216699 0.00163747 0.000768734"/>
              <joint name="left-knee" range="-2.86234 -0.645772" ref="-0.785398" armature="0.09344" damping="1"/>
              <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-knee"/>
              <body name="left-knee-spring" pos="0.06068 0.08241 0">
                <inertial pos="0.0836 0.0034 0" quat="0.504747 0.504747 0.495207 0.495207" mass="0.186" diaginertia="0.000412181 0.0003669 5.20189e-05"/>
                <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-knee-spring"/>
              </body>
              <body name="left-shin" pos="0.06068 0.04741 0">
                <inertial pos="0.18338 0.001169 0.0002123" quat="0.500642 0.491981 0.508669 0.498566" mass="0.577" diaginertia="0.0147311 0.014707 0.000356291"/>
                <joint name="left-shin" stiffness="1500" range="-0.349066 0.349066" damping="0.1"/>
                <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-shin"/>
                <geom class="collision-left" size="0.04 0.21761" pos="0.21738 0.01 0" quat="0.707107 0.0324942 -0.70636 0" type="capsule" group="1"/>
                <body name="left-tarsus" pos="0.43476 0.02 0" quat="0.87462 0 0 0.48481">
                  <inertial pos="0.11046 -0.03058 -0.00131" quat="-0.0204441 0.705009 -0.0329952 0.708135" mass="0.782" diaginertia="0.0136746 0.0135988 0.000387958"/>
                  <joint name="left-tarsus" range="0.872665 2.96706" ref="1.01229" damping="0.1"/>
                  <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-tarsus"/>
                  <geom class="collision-left" size="0.04 0.210398" pos="0.197655 -0.035295 0.00046" quat="0.707879 -0.0157953 -0.706157 0" type="capsule" group="1"/>
                  <body name="left-heel-spring" pos="-0.01269 -0.03059 0.00092" quat="0.209355 0.0108606 -0.0375558 0.977058">
                    <inertial pos="0.081 0.0022 0" quat="0.509194 0.509145 0.488888 0.492425" mass="0.126" diaginertia="0.000222575 0.000200702 2.9323e-05"/>
                    <joint name="left-heel-spring" stiffness="1250" limited="false"/>
                    <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-heel-spring"/>
                  </body>
                  <body name="left-foot-crank" pos="0.058 -0.034 0.02275">
                    <inertial pos="0.00493 2e-05 -0.00215" quat="-0.000325701 0.668237 -0.000197924 0.743948" mass="0.1261" diaginertia="6.37881e-05 4.9621e-05 2.65149e-05"/>
                    <joint name="left-foot-crank" range="-2.44346 -0.523599" damping="1"/>
                    <geom quat="1 0 0 0" type="mesh" mesh="left-foot-crank"/>
                    <body name="left-plantar-rod" pos="0.055 0 -0.00791">
                      <inertial pos="0.17792 0 0" quat="-4.63305e-06 0.707105 4.7087e-06 0.707108" mass="0.1186" diaginertia="0.001775 0.001774 2.779e-06"/>
                      <joint name="left-plantar-rod" limited="false"/>
                      <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-plantar-rod"/>
                    </body>
                  </body>
                  <body name="left-foot" pos="0.408 -0.04 0">
                    <inertial pos="0.00474 0.02748 -0.00014" quat="0.279268 0.655178 -0.270091 0.647921" mass="0.1498" diaginertia="0.000332627 0.000289071 5.27221e-05"/>
                    <joint name="left-foot" range="-2.44346 -0.523599" armature="0.01225" damping="1"/>
                    <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="left-foot"/>
                    <geom name="left-foot-collision" class="collision-left" size="0.02 0.08" pos="0.0084625 0.041199 0" quat="0.707107 -0.45452 -0.541675 0" type="capsule" group="1"/>
                    <site name="left-foot-pt" pos="0.01965 0.05375 0" rgba="0.7 0.2 0.1 1"/>
                    <site name="left-toe" pos="-0.052821 0.092622 0" rgba="0.7 0.2 0.1 1"/>
                    <site name="left-heel" pos="0.069746 -0.010224 0" rgba="0.7 0.2 0.1 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right-hip-roll" pos="0.021 -0.135 0" quat="0.707107 0 0.707107 0">
        <inertial pos="-0.01793 0.0001 -0.04428" quat="0.973759 0.00445531 0.226405 0.0226678" mass="1.82" diaginertia="0.00384401 0.0037929 0.0017221"/>
        <joint name="right-hip-roll" range="-0.392699 0.261799" armature="0.038125" damping="1"/>
        <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-hip-roll"/>
        <body name="right-hip-yaw" pos="0 0 -0.07" quat="0.707107 0 -0.707107 0">
          <inertial pos="0 1e-05 -0.034277" quat="0.707146 -4.94808e-05 -5.92565e-05 0.707067" mass="1.171" diaginertia="0.002803 0.002443 0.000842"/>
          <joint name="right-hip-yaw" range="-0.392699 0.392699" armature="0.038125" damping="1"/>
          <geom quat="1 0 0 0" type="mesh" mesh="right-hip-yaw"/>
          <body name="right-hip-pitch" pos="0 0 -0.09" quat="-0.5 -0.5 -0.5 0.5">
            <inertial pos="0.05946 5e-05 0.03581" quat="-0.0115345 0.708146 -0.00152796 0.70597" mass="5.52" diaginertia="0.0302574 0.0297176 0.010894"/>
            <joint name="right-hip-pitch" range="-0.872665 1.39626" armature="0.09344" damping="1"/>
            <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-hip-pitch"/>
            <geom class="collision" size="0.08 0.0600422" pos="0.06 0 0.03775" quat="0.720234 0 -0.693731 0" type="capsule" group="1"/>
            <body name="right-achilles-rod" pos="0 0 -0.045" quat="0.946514 0.0145065 -0.042981 -0.319458">
              <inertial pos="0.24719 0 0" quat="-2.99688e-06 0.707108 2.90192e-06 0.707106" mass="0.1567" diaginertia="0.004488 0.004487 3.754e-06"/>
              <joint name="right-achilles-rod" type="ball" damping="0.01" limited="false"/>
              <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-achilles-rod"/>
            </body>
            <body name="right-knee" pos="0.12 0 -0.0045" quat="0.92388 0 0 -0.382683">
              <inertial pos="0.023 0.03207 0.002181" quat="0.638782 0.329883 -0.605859 0.340689" mass="0.7578" diaginertia="0.00216699 0.00163747 0.000768734"/>
              <joint name="right-knee" range="-2.86234 -0.645772" ref="-0.785398" armature="0.09344" damping="1"/>
              <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-knee"/>
              <body name="right-knee-spring" pos="0.06068 0.08241 0">
                <inertial pos="0.0836 0.0034 0" quat="0.504747 0.504747 0.495207 0.495207" mass="0.186" diaginertia="0.000412181 0.0003669 5.20189e-05"/>
                <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-knee-spring"/>
              </body>
              <body name="right-shin" pos="0.06068 0.04741 0">
                <inertial pos="0.18338 0.001169 -0.0002123" quat="0.491981 0.500642 0.498566 0.508669" mass="0.577" diaginertia="0.0147311 0.014707 0.000356291"/>
                <joint name="right-shin" stiffness="1500" range="-0.349066 0.349066" damping="0.1"/>
                <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-shin"/>
                <geom class="collision-right" size="0.04 0.21761" pos="0.21738 0.01 0" quat="0.707107 0.0324942 -0.70636 0" type="capsule" group="1"/>
                <body name="right-tarsus" pos="0.43476 0.02 0" quat="0.87462 0 0 0.48481">
                  <inertial pos="0.11046 -0.03058 0.00131" quat="0.0329952 0.708135 0.0204441 0.705009" mass="0.782" diaginertia="0.0136746 0.0135988 0.000387958"/>
                  <joint name="right-tarsus" range="0.872665 2.96706" ref="1.01229" damping="0.1"/>
                  <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-tarsus"/>
                  <geom class="collision-right" size="0.04 0.210398" pos="0.197655 -0.035295 -0.00046" quat="0.706333 -0.0158299 -0.707702 0" type="capsule" group="1"/>
                  <body name="right-heel-spring" pos="-0.01269 -0.03059 -0.00092" quat="0.209355 -0.0108606 0.0375558 0.977058">
                    <inertial pos="0.081 0.0022 0" quat="0.509145 0.509194 0.492425 0.488888" mass="0.126" diaginertia="0.000222575 0.000200702 2.9323e-05"/>
                    <joint name="right-heel-spring" stiffness="1250" limited="false"/>
                    <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-heel-spring"/>
                  </body>
                  <body name="right-foot-crank" pos="0.058 -0.034 -0.02275">
                    <inertial pos="0.00493 2e-05 0.00215" quat="0.000197924 0.743948 0.000325701 0.668237" mass="0.1261" diaginertia="6.37881e-05 4.9621e-05 2.65149e-05"/>
                    <joint name="right-foot-crank" range="-2.44346 -0.523599" damping="1"/>
                    <geom quat="1 0 0 0" type="mesh" mesh="right-foot-crank"/>
                    <body name="right-plantar-rod" pos="0.055 0 0.00791">
                      <inertial pos="0.17792 0 0" quat="-4.7087e-06 0.707108 4.63305e-06 0.707105" mass="0.1186" diaginertia="0.001775 0.001774 2.779e-06"/>
                      <joint name="right-plantar-rod" limited="false"/>
                      <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-plantar-rod"/>
                    </body>
                  </body>
                  <body name="right-foot" pos="0.408 -0.04 0">
                    <inertial pos="0.00474 0.02748 0.00014" quat="0.270091 0.647921 -0.279268 0.655178" mass="0.1498" diaginertia="0.000332627 0.000289071 5.27221e-05"/>
                    <joint name="right-foot" range="-2.44346 -0.523599" armature="0.01225" damping="1"/>
                    <geom pos="0 0 0" quat="1 0 0 0" type="mesh" mesh="right-foot"/>
                    <geom name="right-foot-collision" class="collision-right" size="0.02 0.08" pos="0.0084625 0.041199 0" quat="0.707107 -0.45452 -0.541675 0" type="capsule" group="1"/>
                    <site name="right-foot-pt" pos="0.01965 0.05375 0" rgba="0.1 0.7 0.2 1"/>
                    <site name="right-toe" pos="-0.052821 0.092622 0" rgba="0.1 0.7 0.2 1"/>
                    <site name="right-heel" pos="0.069746 -0.010224 0" rgba="0.1 0.7 0.2 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="left-plantar-rod-eq" body1="left-plantar-rod" body2="left-foot" anchor="0.35012 0 0"/>
    <connect name="left-achilles-rod-eq" body1="left-achilles-rod" body2="left-heel-spring" anchor="0.5012 0 0"/>
    <connect name="right-plantar-rod-eq" body1="right-plantar-rod" body2="right-foot" anchor="0.35012 0 0"/>
    <connect name="right-achilles-rod-eq" body1="right-achilles-rod" body2="right-heel-spring" anchor="0.5012 0 0"/>
  </equality>

  <actuator>
    <general name="left-hip-roll" joint="left-hip-roll" ctrlrange="-4.5 4.5" gear="25" user="2900"/>
    <general name="left-hip-yaw" joint="left-hip-yaw" ctrlrange="-4.5 4.5" gear="25" user="2900"/>
    <general name="left-hip-pitch" joint="left-hip-pitch" ctrlrange="-12.2 12.2" gear="16" user="1300"/>
    <general name="left-knee" joint="left-knee" ctrlrange="-12.2 12.2" gear="16" user="1300"/>
    <general name="left-foot" joint="left-foot" ctrlrange="-0.9 0.9" gear="50" user="5500"/>
    <general name="right-hip-roll" joint="right-hip-roll" ctrlrange="-4.5 4.5" gear="25" user="2900"/>
    <general name="right-hip-yaw" joint="right-hip-yaw" ctrlrange="-4.5 4.5" gear="25" user="2900"/>
    <general name="right-hip-pitch" joint="right-hip-pitch" ctrlrange="-12.2 12.2" gear="16" user="1300"/>
    <general name="right-knee" joint="right-knee" ctrlrange="-12.2 12.2" gear="16" user="1300"/>
    <general name="right-foot" joint="right-foot" ctrlrange="-0.9 0.9" gear="50" user="5500"/>
  </actuator>

  <sensor>

    <actuatorpos actuator="left-hip-roll" name="left-hip-roll-input" user="13"/>

    <actuatorpos actuator="left-hip-yaw" name="left-hip-yaw-input" user="13"/>

    <actuatorpos actuator="left-hip-pitch" name="left-hip-pitch-input" user="13"/>

    <actuatorpos actuator="left-knee" name="left-knee-input" user="13"/>

    <actuatorpos actuator="left-foot" name="left-foot-input" user="18"/>
    <jointpos joint="left-shin" name="left-shin-output" noise="0.0002" user="18"/>
    <jointpos joint="left-tarsus" name="left-tarsus-output" noise="0.0002" user="18"/>
    <jointpos joint="left-foot" name="left-foot-output" user="13"/>

    <actuatorpos actuator="right-hip-roll" name="right-hip-roll-input" user="13"/>

    <actuatorpos actuator="right-hip-yaw" name="right-hip-yaw-input" user="13"/>

    <actuatorpos actuator="right-hip-pitch" name="right-hip-pitch-input" user="13"/>

    <actuatorpos actuator="right-knee" name="right-knee-input" user="13"/>

    <actuatorpos actuator="right-foot" name="right-foot-input" user="18"/>
    <jointpos joint="right-shin" name="right-shin-output" noise="0.0002" user="18"/>
    <jointpos joint="right-tarsus" name="right-tarsus-output" noise="0.0002" user="18"/>
    <jointpos joint="right-foot" name="right-foot-output" user="13"/>
    <framequat objtype="site" objname="imu" name="pelvis-orientation"/>
    <gyro site="imu" name="pelvis-angular-velocity" cutoff="34.9" noise="0.0005"/>
    <accelerometer site="imu" name="pelvis-linear-acceleration" cutoff="157" noise="0.01"/>
    <magnetometer site="imu" name="pelvis-magnetometer"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.952189 1 0 0 0 -0.0003878 -8.23785e-05 0.499841 0.962202 -0.0170359 0.0249292 -0.270656 -1.30561 -0.036616 1.61668 -0.0256626 -1.53674 1.51832 -1.64461 0.00363824 -0.00100033 0.516744 0.962714 0.0161138 -0.02443 -0.268933 -1.30161 -0.0369683 1.61741 -0.0282345 -1.55747 1.53905 -1.66514"/>
  </keyframe>
</mujoco>
