<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Tunable3" instantiationToken="{tunable3-test}"
  generationTool="turret-cosim tests">
  <ModelExchange modelIdentifier="Tunable3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="1" causality="output" variability="continuous"/>
    <Float64 name="der(x)" valueReference="2" causality="local" variability="continuous" derivative="1"/>
    <Float64 name="k" valueReference="3" causality="parameter" variability="tunable" start="1"/>
    <Int32 name="violations" valueReference="4" causality="output" variability="discrete"/>
    <Float64 name="k_used" valueReference="5" causality="local" variability="discrete"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <ContinuousStateDerivative valueReference="2" dependencies=""/>
    <InitialUnknown valueReference="1"/>
  </ModelStructure>
</fmiModelDescription>
