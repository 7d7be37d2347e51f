<?xml version="1.0" encoding="UTF-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>0.001</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="cart" source="../../build/RailCart.fmu">
      <InitialValues>
        <InitialValue variable="J1">
          <Real value="56.0"/>
        </InitialValue>
        <InitialValue variable="J2">
          <Real value="20.0"/>
        </InitialValue>
        <InitialValue variable="J3">
          <Real value="2.0"/>
        </InitialValue>
        <InitialValue variable="J4">
          <Real value="3400.0"/>
        </InitialValue>
        <InitialValue variable="m1">
          <Real value="6000.0"/>
        </InitialValue>
        <InitialValue variable="m2">
          <Real value="10000.0"/>
        </InitialValue>
        <InitialValue variable="L">
          <Real value="6.0"/>
        </InitialValue>
        <InitialValue variable="R">
          <Real value="0.1"/>
        </InitialValue>
        <InitialValue variable="r">
          <Real value="0.25"/>
        </InitialValue>
        <InitialValue variable="c1">
          <Real value="10000000.0"/>
        </InitialValue>
        <InitialValue variable="c2">
          <Real value="4000000.0"/>
        </InitialValue>
        <InitialValue variable="c3">
          <Real value="300000.0"/>
        </InitialValue>
        <InitialValue variable="b1">
          <Real value="2000.0"/>
        </InitialValue>
        <InitialValue variable="b2">
          <Real value="100.0"/>
        </InitialValue>
        <InitialValue variable="b3">
          <Real value="200.0"/>
        </InitialValue>
        <InitialValue variable="b6">
          <Real value="25000.0"/>
        </InitialValue>
        <InitialValue variable="g">
          <Real value="9.81"/>
        </InitialValue>
        <InitialValue variable="W">
          <Real value="3100.0"/>
        </InitialValue>
        <InitialValue variable="i1">
          <Real value="7.5"/>
        </InitialValue>
        <InitialValue variable="i2">
          <Real value="10.0"/>
        </InitialValue>
        <InitialValue variable="l_min">
          <Real value="1.0"/>
        </InitialValue>
        <InitialValue variable="l_max">
          <Real value="12.0"/>
        </InitialValue>
        <InitialValue variable="small_angle">
          <Boolean value="false"/>
        </InitialValue>
        <InitialValue variable="solver">
          <Integer value="0"/>
        </InitialValue>
        <InitialValue variable="rk4_dt">
          <Real value="0.0001"/>
        </InitialValue>
        <InitialValue variable="default_tolerance">
          <Real value="1e-06"/>
        </InitialValue>
        <InitialValue variable="M1st">
          <Real value="0.0"/>
        </InitialValue>
        <InitialValue variable="M2st">
          <Real value="0.0"/>
        </InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="travel" source="../../build/MotorCharacteristic.fmu">
      <InitialValues>
        <InitialValue variable="characteristic">
          <Integer value="3"/>
        </InitialValue>
        <InitialValue variable="control">
          <Integer value="0"/>
        </InitialValue>
        <InitialValue variable="shaper">
          <Integer value="0"/>
        </InitialValue>
        <InitialValue variable="P_n">
          <Real value="3000.0"/>
        </InitialValue>
        <InitialValue variable="n_n">
          <Real value="1430.0"/>
        </InitialValue>
        <InitialValue variable="n_s">
          <Real value="1500.0"/>
        </InitialValue>
        <InitialValue variable="lambda_k">
          <Real value="2.5"/>
        </InitialValue>
        <InitialValue variable="M_k">
          <Real value="50.08"/>
        </InitialValue>
        <InitialValue variable="s_k">
          <Real value="0.2236"/>
        </InitialValue>
        <InitialValue variable="M_start">
          <Real value="429.3"/>
        </InitialValue>
        <InitialValue variable="n_0">
          <Real value="1500.0"/>
        </InitialValue>
        <InitialValue variable="i">
          <Real value="75.0"/>
        </InitialValue>
        <InitialValue variable="eta">
          <Real value="0.94"/>
        </InitialValue>
        <InitialValue variable="ramp_time">
          <Real value="2.0"/>
        </InitialValue>
        <InitialValue variable="jerk_time">
          <Real value="0.0"/>
        </InitialValue>
        <InitialValue variable="K_p">
          <Real value="4.0"/>
        </InitialValue>
        <InitialValue variable="T_i">
          <Real value="0.2"/>
        </InitialValue>
        <InitialValue variable="M_max">
          <Real value="30.0"/>
        </InitialValue>
        <InitialValue variable="shaper_omega">
          <Real value="1.278671"/>
        </InitialValue>
        <InitialValue variable="direction">
          <Integer value="1"/>
        </InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="hoist" source="../../build/MotorCharacteristic.fmu">
      <InitialValues>
        <InitialValue variable="characteristic">
          <Integer value="3"/>
        </InitialValue>
        <InitialValue variable="control">
          <Integer value="0"/>
        </InitialValue>
        <InitialValue variable="shaper">
          <Integer value="0"/>
        </InitialValue>
        <InitialValue variable="P_n">
          <Real value="15000.0"/>
        </InitialValue>
        <InitialValue variable="n_n">
          <Real value="1420.0"/>
        </InitialValue>
        <InitialValue variable="n_s">
          <Real value="1500.0"/>
        </InitialValue>
        <InitialValue variable="lambda_k">
          <Real value="2.8"/>
        </InitialValue>
        <InitialValue variable="M_k">
          <Real value="282.4"/>
        </InitialValue>
        <InitialValue variable="s_k">
          <Real value="0.2888"/>
        </InitialValue>
        <InitialValue variable="M_start">
          <Real value="1891.0"/>
        </InitialValue>
        <InitialValue variable="n_0">
          <Real value="1500.0"/>
        </InitialValue>
        <InitialValue variable="i">
          <Real value="150.0"/>
        </InitialValue>
        <InitialValue variable="eta">
          <Real value="0.92"/>
        </InitialValue>
        <InitialValue variable="ramp_time">
          <Real value="2.0"/>
        </InitialValue>
        <InitialValue variable="jerk_time">
          <Real value="0.0"/>
        </InitialValue>
        <InitialValue variable="K_p">
          <Real value="3.0"/>
        </InitialValue>
        <InitialValue variable="T_i">
          <Real value="0.2"/>
        </InitialValue>
        <InitialValue variable="M_max">
          <Real value="151.0"/>
        </InitialValue>
        <InitialValue variable="shaper_omega">
          <Real value="1.278671"/>
        </InitialValue>
        <InitialValue variable="direction">
          <Integer value="1"/>
        </InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableConnection>
      <Variable simulator="cart" name="dq[1]"/>
      <Variable simulator="travel" name="w"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="travel" name="M"/>
      <Variable simulator="cart" name="M1"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="cart" name="dq[5]"/>
      <Variable simulator="hoist" name="w"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="hoist" name="M"/>
      <Variable simulator="cart" name="M2"/>
    </VariableConnection>
  </Connections>
</OspSystemStructure>
