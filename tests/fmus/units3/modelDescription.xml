<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Units3" instantiationToken="{units3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="Units3" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="deg/s"><BaseUnit s="-1" rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="kN.m"><BaseUnit kg="1" m="2" s="-2" factor="1000"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="AngularVelocity" quantity="AngularVelocity" unit="deg/s"/>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="torque_knm" valueReference="1" causality="input" variability="continuous" unit="kN.m" start="0"/>
    <Float64 name="rate_dps" valueReference="2" causality="output" variability="continuous" declaredType="AngularVelocity"/>
    <Float64 name="angle_deg" valueReference="3" causality="output" variability="continuous" unit="deg"/>
    <Float64 name="motor_temp" valueReference="4" causality="output" variability="continuous" unit="degC"/>
    <Float64 name="tau_s" valueReference="5" causality="parameter" variability="fixed" unit="s" start="0.05"/>
    <Float64 name="dps_per_knm" valueReference="6" causality="parameter" variability="fixed" start="30"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
  </ModelStructure>
</fmiModelDescription>
