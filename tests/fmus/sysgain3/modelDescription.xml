<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="SysGain3" instantiationToken="{sysgain3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="SysGain3" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous" unit="rad/s"/>
    <Float64 name="k" valueReference="3" causality="parameter" variability="tunable" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="1"/>
    <InitialUnknown valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
