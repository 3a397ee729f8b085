<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="SysCount2" guid="{syscount2-test}"
  generationTool="turret-cosim tests" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="SysCount2" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="n" valueReference="0" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="m" valueReference="1" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="b" valueReference="0" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="nb" valueReference="1" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1"/><Unknown index="4" dependencies="3"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
