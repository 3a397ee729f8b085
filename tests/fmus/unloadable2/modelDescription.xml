<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Unloadable2" guid="{unloadable2-test}"
  generationTool="turret-cosim tests" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Unloadable2" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="warn_at_s" valueReference="2" causality="parameter" variability="tunable"><Real start="-1"/></ScalarVariable>
    <ScalarVariable name="fail_at_s" valueReference="3" causality="parameter" variability="tunable"><Real start="-1"/></ScalarVariable>
    <ScalarVariable name="nan_at_s" valueReference="4" causality="parameter" variability="tunable"><Real start="-1"/></ScalarVariable>
    <ScalarVariable name="terminate_at_s" valueReference="5" causality="parameter" variability="tunable"><Real start="-1"/></ScalarVariable>
    <ScalarVariable name="fail_status" valueReference="0" causality="parameter" variability="tunable"><Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>
