<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Clock3" instantiationToken="{clock3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="Clock3" canHandleVariableCommunicationStepSize="true"/>
  <ModelExchange modelIdentifier="Clock3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Clock name="tick" valueReference="1" causality="input" variability="discrete" intervalVariability="triggered"/>
    <Int32 name="count" valueReference="2" causality="output" variability="discrete" clocks="1"/>
    <Float64 name="u" valueReference="3" causality="input" variability="continuous" start="0"/>
    <Float64 name="y" valueReference="4" causality="output" variability="continuous"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
    <Output valueReference="4"/>
    <InitialUnknown valueReference="4"/>
  </ModelStructure>
</fmiModelDescription>
