<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Arrays3" instantiationToken="{arrays3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="Arrays3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="k" valueReference="2" causality="parameter" variability="tunable" start="1 2 3">
      <Dimension valueReference="1"/>
    </Float64>
    <Float64 name="y" valueReference="3" causality="output" variability="continuous">
      <Dimension valueReference="1"/>
    </Float64>
    <Float64 name="A" valueReference="4" causality="output" variability="continuous">
      <Dimension start="2"/><Dimension start="2"/>
    </Float64>
    <Float64 name="u" valueReference="5" causality="input" variability="continuous" start="0 0">
      <Dimension start="2"/>
    </Float64>
    <Float64 name="w" valueReference="6" causality="output" variability="continuous"/>
    <Float64 name="scale" valueReference="7" causality="parameter" variability="tunable" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3"/>
    <Output valueReference="4"/>
    <Output valueReference="6"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="6"/>
  </ModelStructure>
</fmiModelDescription>
