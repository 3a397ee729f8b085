<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="SysInt3" instantiationToken="{sysint3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="SysInt3" canHandleVariableCommunicationStepSize="true"/>
  <ModelExchange modelIdentifier="SysInt3"/>
  <UnitDefinitions>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="x" valueReference="2" causality="output" variability="continuous" unit="rad"/>
    <Float64 name="x0" valueReference="3" causality="parameter" variability="fixed" unit="rad" start="0"/>
    <Float64 name="der(x)" valueReference="4" causality="local" variability="continuous" derivative="2"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <ContinuousStateDerivative valueReference="4" dependencies="1"/>
    <InitialUnknown valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
