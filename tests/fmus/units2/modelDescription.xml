<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Units2" guid="{units2-test}"
  generationTool="turret-cosim tests" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Units2" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="deg/s"><BaseUnit s="-1" rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="1"/>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real unit="1" start="0"/></ScalarVariable>
    <ScalarVariable name="rate_dps" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real unit="deg/s"/></ScalarVariable>
    <ScalarVariable name="angle_deg" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real unit="deg"/></ScalarVariable>
    <ScalarVariable name="motor_temp" valueReference="3" causality="output" variability="continuous" initial="calculated"><Real unit="degC"/></ScalarVariable>
    <ScalarVariable name="tau_s" valueReference="4" causality="parameter" variability="fixed"><Real unit="s" start="0.05" min="0.001" max="10"/></ScalarVariable>
    <ScalarVariable name="gain_dps" valueReference="5" causality="parameter" variability="fixed"><Real unit="deg/s" start="60"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2"/><Unknown index="3"/><Unknown index="4"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
