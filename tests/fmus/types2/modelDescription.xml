<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Types2" guid="{types2-test}"
  generationTool="turret-cosim tests" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Types2" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <SimpleType name="Gear">
      <Enumeration><Item name="Low" value="1"/><Item name="High" value="2"/></Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="gain" valueReference="0" causality="parameter" variability="tunable"><Real start="1.5"/></ScalarVariable>
    <ScalarVariable name="r_out" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="n_teeth" valueReference="0" causality="parameter" variability="fixed"><Integer start="12"/></ScalarVariable>
    <ScalarVariable name="i_out" valueReference="1" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="gear" valueReference="2" causality="parameter" variability="tunable"><Enumeration declaredType="Gear" start="2"/></ScalarVariable>
    <ScalarVariable name="e_out" valueReference="3" causality="output" variability="discrete" initial="calculated"><Enumeration declaredType="Gear"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="0" causality="parameter" variability="fixed"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="b_out" valueReference="1" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="fixed"><String start="abc"/></ScalarVariable>
    <ScalarVariable name="s_out" valueReference="1" causality="output" variability="discrete" initial="calculated"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/><Unknown index="4"/><Unknown index="6"/><Unknown index="8"/>
      <Unknown index="10"/><Unknown index="12"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
