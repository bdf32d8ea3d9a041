<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="feedthrough"
  instantiationToken="{307dbb8a-f30d-40eb-b07c-fec0c3caa8ea}"
  description="y = gain*u + offset (direct feedthrough) and the integral of u (bench test FMU)"
  generationTool="bench fmus/common"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="feedthrough"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad.s"><BaseUnit rad="1" s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" unit="rad" start="0"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous" initial="calculated" unit="rad" description="gain*u + offset"/>
    <Float64 name="integral" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="rad.s" description="integral of u"/>
    <Float64 name="gain" valueReference="4" causality="parameter" variability="tunable" initial="exact" start="2"/>
    <Float64 name="offset" valueReference="5" causality="parameter" variability="tunable" initial="exact" unit="rad" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="1"/>
    <Output valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="1 4 5"/>
    <InitialUnknown valueReference="3" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
