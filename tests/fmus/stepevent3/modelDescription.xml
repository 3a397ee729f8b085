<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="StepEvent3" instantiationToken="{stepevent3-test}"
  generationTool="turret-cosim tests">
  <ModelExchange modelIdentifier="StepEvent3" needsCompletedIntegratorStep="true"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous"/>
    <Float64 name="der(x)" valueReference="2" causality="local" variability="continuous" derivative="1"/>
    <Float64 name="rate" valueReference="3" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="threshold" valueReference="4" causality="parameter" variability="fixed" start="0.01234"/>
    <Float64 name="peak" valueReference="5" causality="output" variability="discrete"/>
    <Int32 name="resets" valueReference="6" causality="output" variability="discrete"/>
    <Int32 name="calls" valueReference="7" causality="output" variability="discrete"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="5" dependencies=""/>
    <Output valueReference="6" dependencies=""/>
    <Output valueReference="7" dependencies=""/>
    <ContinuousStateDerivative valueReference="2" dependencies=""/>
    <InitialUnknown valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
