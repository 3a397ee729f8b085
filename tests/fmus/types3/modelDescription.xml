<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Types3" instantiationToken="{types3-test}"
  generationTool="turret-cosim tests">
  <CoSimulation modelIdentifier="Types3" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <EnumerationType name="Gear"><Item name="Low" value="1"/><Item name="High" value="2"/></EnumerationType>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="f64_par" valueReference="1" causality="parameter" variability="tunable" start="1.5"/>
    <Float64 name="f64_out" valueReference="2" causality="output" variability="continuous"/>
    <Float32 name="f32_par" valueReference="3" causality="parameter" variability="fixed" start="0.25"/>
    <Float32 name="f32_out" valueReference="4" causality="output" variability="continuous"/>
    <Int8 name="i8_par" valueReference="5" causality="parameter" variability="fixed" start="-5"/>
    <Int8 name="i8_out" valueReference="6" causality="output" variability="discrete"/>
    <UInt8 name="u8_par" valueReference="7" causality="parameter" variability="fixed" start="200"/>
    <UInt8 name="u8_out" valueReference="8" causality="output" variability="discrete"/>
    <Int16 name="i16_par" valueReference="9" causality="parameter" variability="fixed" start="-300"/>
    <Int16 name="i16_out" valueReference="10" causality="output" variability="discrete"/>
    <UInt16 name="u16_par" valueReference="11" causality="parameter" variability="fixed" start="60000"/>
    <UInt16 name="u16_out" valueReference="12" causality="output" variability="discrete"/>
    <Int32 name="n_teeth" valueReference="13" causality="parameter" variability="tunable" start="12"/>
    <Int32 name="i32_out" valueReference="14" causality="output" variability="discrete"/>
    <UInt32 name="u32_par" valueReference="15" causality="parameter" variability="fixed" start="4000000000"/>
    <UInt32 name="u32_out" valueReference="16" causality="output" variability="discrete"/>
    <Int64 name="i64_par" valueReference="17" causality="parameter" variability="fixed" start="-5000000000"/>
    <Int64 name="i64_out" valueReference="18" causality="output" variability="discrete"/>
    <UInt64 name="u64_par" valueReference="19" causality="parameter" variability="fixed" start="10000000000"/>
    <UInt64 name="u64_out" valueReference="20" causality="output" variability="discrete"/>
    <Boolean name="flag" valueReference="21" causality="parameter" variability="fixed" start="false"/>
    <Boolean name="b_out" valueReference="22" causality="output" variability="discrete"/>
    <Enumeration name="gear" valueReference="23" causality="parameter" variability="tunable" declaredType="Gear" start="2"/>
    <Enumeration name="e_out" valueReference="24" causality="output" variability="discrete" declaredType="Gear"/>
    <String name="label" valueReference="25" causality="parameter" variability="fixed"><Start value="abc"/></String>
    <String name="s_out" valueReference="26" causality="output" variability="discrete"/>
    <Binary name="blob" valueReference="27" causality="parameter" variability="fixed"><Start value="0a0b"/></Binary>
    <Binary name="bin_out" valueReference="28" causality="output" variability="discrete"/>
    <Float64 name="u" valueReference="29" causality="input" variability="continuous" start="0"/>
    <Float64 name="y" valueReference="30" causality="output" variability="continuous"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
    <Output valueReference="4"/>
    <Output valueReference="6"/>
    <Output valueReference="8"/>
    <Output valueReference="10"/>
    <Output valueReference="12"/>
    <Output valueReference="14"/>
    <Output valueReference="16"/>
    <Output valueReference="18"/>
    <Output valueReference="20"/>
    <Output valueReference="22"/>
    <Output valueReference="24"/>
    <Output valueReference="26"/>
    <Output valueReference="28"/>
    <Output valueReference="30"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="14"/>
    <InitialUnknown valueReference="16"/>
    <InitialUnknown valueReference="18"/>
    <InitialUnknown valueReference="20"/>
    <InitialUnknown valueReference="22"/>
    <InitialUnknown valueReference="24"/>
    <InitialUnknown valueReference="26"/>
    <InitialUnknown valueReference="28"/>
    <InitialUnknown valueReference="30"/>
  </ModelStructure>
</fmiModelDescription>
