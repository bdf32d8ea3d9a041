<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="lag"
  instantiationToken="{7e39dc9d-7026-458a-9247-68271f0762bf}"
  description="First-order lag K/(T s + 1) (bench test FMU)"
  generationTool="bench fmus/common"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="lag"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="simulation time"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0" description="input"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous" initial="calculated" description="lag output"/>
    <Float64 name="K" valueReference="3" causality="parameter" variability="fixed" initial="exact" start="1" description="static gain"/>
    <Float64 name="T" valueReference="4" causality="parameter" variability="fixed" initial="exact" unit="s" start="0.1" description="time constant"/>
    <Float64 name="y0" valueReference="5" causality="parameter" variability="fixed" initial="exact" start="0" description="initial output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="5"/>
  </ModelStructure>
</fmiModelDescription>
