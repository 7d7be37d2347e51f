<?xml version="1.0" encoding="UTF-8"?>
<ecos:CsvConfig xmlns:ecos="http://github.com/Ecos-platform/libecos/resources/schema/CsvConfig" decimationFactor="10">
  <ecos:components>
    <ecos:component name="cart">
      <ecos:variable name="M1"/>
      <ecos:variable name="M2"/>
      <ecos:variable name="M1st"/>
      <ecos:variable name="M2st"/>
      <ecos:variable name="q[1]"/>
      <ecos:variable name="q[2]"/>
      <ecos:variable name="q[3]"/>
      <ecos:variable name="q[4]"/>
      <ecos:variable name="q[5]"/>
      <ecos:variable name="q[6]"/>
      <ecos:variable name="dq[1]"/>
      <ecos:variable name="dq[2]"/>
      <ecos:variable name="dq[3]"/>
      <ecos:variable name="dq[4]"/>
      <ecos:variable name="dq[5]"/>
      <ecos:variable name="dq[6]"/>
      <ecos:variable name="M_coupling"/>
      <ecos:variable name="M_shaft2"/>
      <ecos:variable name="M_shaft3"/>
      <ecos:variable name="F_traction"/>
      <ecos:variable name="M_brake"/>
      <ecos:variable name="F_resistance"/>
      <ecos:variable name="M_hoist_brake"/>
      <ecos:variable name="v_cart"/>
      <ecos:variable name="a_cart"/>
      <ecos:variable name="swing_deg"/>
      <ecos:variable name="rope_length"/>
      <ecos:variable name="v_hoist"/>
      <ecos:variable name="x_payload"/>
      <ecos:variable name="y_payload"/>
      <ecos:variable name="rope_tension"/>
      <ecos:variable name="n_motor"/>
      <ecos:variable name="E_kin"/>
      <ecos:variable name="E_pot"/>
      <ecos:variable name="E_diss"/>
      <ecos:variable name="W_in"/>
      <ecos:variable name="E_residual"/>
      <ecos:variable name="brake_holding"/>
      <ecos:variable name="cart_standstill"/>
      <ecos:variable name="hoist_brake_holding"/>
    </ecos:component>
    <ecos:component name="travel">
      <ecos:variable name="w"/>
      <ecos:variable name="direction"/>
      <ecos:variable name="M"/>
      <ecos:variable name="M_motor"/>
      <ecos:variable name="n_motor"/>
      <ecos:variable name="slip"/>
      <ecos:variable name="P"/>
    </ecos:component>
    <ecos:component name="hoist">
      <ecos:variable name="w"/>
      <ecos:variable name="direction"/>
      <ecos:variable name="M"/>
      <ecos:variable name="M_motor"/>
      <ecos:variable name="n_motor"/>
      <ecos:variable name="slip"/>
      <ecos:variable name="P"/>
    </ecos:component>
  </ecos:components>
</ecos:CsvConfig>
