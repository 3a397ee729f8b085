<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Status3" instantiationToken="{status3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="Status3" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous"/>
    <Float64 name="fail_at_s" valueReference="3" causality="parameter" variability="tunable" start="-1"/>
    <Float64 name="terminate_at_s" valueReference="4" causality="parameter" variability="tunable" start="-1"/>
    <Int32 name="fail_status" valueReference="5" causality="parameter" variability="tunable" start="3"/>
    <Float64 name="nan_at_s" valueReference="6" causality="parameter" variability="tunable" start="-1"/>
    <Float64 name="warn_at_s" valueReference="7" causality="parameter" variability="tunable" start="-1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
    <InitialUnknown valueReference="2"/>
  </ModelStructure>
</fmiModelDescription>
