<?xml version="1.0" encoding="UTF-8"?>
<ecos:Scenario xmlns:ecos="http://github.com/Ecos-platform/libecos/resources/schema/ScenarioConfig" name="RailCartSystem">
  <ecos:action t="1.0">
    <ecos:variable id="hoist::direction">
      <ecos:integer value="0"/>
    </ecos:variable>
    <ecos:variable id="cart::M2st">
      <ecos:real value="20000.0"/>
    </ecos:variable>
  </ecos:action>
  <ecos:action t="1.5">
    <ecos:variable id="travel::direction">
      <ecos:integer value="0"/>
    </ecos:variable>
    <ecos:variable id="cart::M1st">
      <ecos:real value="3000.0"/>
    </ecos:variable>
  </ecos:action>
</ecos:Scenario>
