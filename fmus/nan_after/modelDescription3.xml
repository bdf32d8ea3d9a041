<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="nan_after" instantiationToken="{648739b3-1626-46e3-b487-cd8b5d9cbc6d}"
  description="y = sqrt(t_nan - t), NaN after t_nan (bench test FMU)"
  generationTool="bench fmus/common" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="nan_after" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="t_nan" valueReference="2" causality="parameter" variability="fixed" initial="exact" unit="s" start="0.25"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <InitialUnknown valueReference="1" dependencies="2"/>
  </ModelStructure>
</fmiModelDescription>
