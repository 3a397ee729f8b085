<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Bounce3" instantiationToken="{bounce3-test}"
  generationTool="turret-cosim tests">
  <ModelExchange modelIdentifier="Bounce3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="h" valueReference="1" causality="output" variability="continuous" unit="m"/>
    <Float64 name="der(h)" valueReference="2" causality="local" variability="continuous" derivative="1"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" unit="m/s"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" derivative="3"/>
    <Float64 name="g" valueReference="5" causality="parameter" variability="fixed" start="9.81"/>
    <Float64 name="e" valueReference="6" causality="parameter" variability="tunable" start="0.8"/>
    <Float64 name="h0" valueReference="7" causality="parameter" variability="fixed" start="1"/>
    <Float64 name="kick_at_s" valueReference="8" causality="parameter" variability="fixed" start="-1"/>
    <Float64 name="kick_v" valueReference="9" causality="parameter" variability="fixed" start="0"/>
    <Float64 name="f" valueReference="10" causality="input" variability="continuous" start="0"/>
    <Float64 name="z" valueReference="11" causality="local" variability="continuous"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="3"/>
    <ContinuousStateDerivative valueReference="2"/>
    <ContinuousStateDerivative valueReference="4"/>
    <InitialUnknown valueReference="1"/>
    <InitialUnknown valueReference="3"/>
    <EventIndicator valueReference="11"/>
  </ModelStructure>
</fmiModelDescription>
