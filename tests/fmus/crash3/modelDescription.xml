<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Crash3" instantiationToken="{crash3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="Crash3" canHandleVariableCommunicationStepSize="true"/>
  <ModelExchange modelIdentifier="Crash3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous"/>
    <Float64 name="crash_at_s" valueReference="3" causality="parameter" variability="tunable" start="-1"/>
    <Int32 name="crash_mode" valueReference="4" causality="parameter" variability="tunable" start="1"/>
    <Float64 name="der(y)" valueReference="5" causality="local" variability="continuous" derivative="2"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <ContinuousStateDerivative valueReference="5"/>
    <InitialUnknown valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
