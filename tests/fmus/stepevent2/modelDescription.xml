<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="StepEvent2" guid="{stepevent2-test}"
  generationTool="turret-cosim tests" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="StepEvent2"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="1" causality="local" variability="continuous" initial="calculated"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="rate" valueReference="2" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="threshold" valueReference="3" causality="parameter" variability="fixed"><Real start="0.01234"/></ScalarVariable>
    <ScalarVariable name="peak" valueReference="4" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="resets" valueReference="0" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="calls" valueReference="1" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/><Unknown index="5" dependencies=""/><Unknown index="6" dependencies=""/><Unknown index="7" dependencies=""/></Outputs>
    <Derivatives><Unknown index="2" dependencies=""/></Derivatives>
  </ModelStructure>
</fmiModelDescription>
