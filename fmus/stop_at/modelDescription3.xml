<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="stop_at" instantiationToken="{b2db0008-a281-46e7-8b4c-64ee753e95b0}"
  description="y = t + u; requests termination at stop_time (bench test FMU)"
  generationTool="bench fmus/common" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="stop_at" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" unit="s" start="0"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous" initial="calculated" unit="s"/>
    <Float64 name="stop_time" valueReference="3" causality="parameter" variability="fixed" initial="exact" unit="s" start="0.5"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="1"/>
    <InitialUnknown valueReference="2" dependencies="1"/>
  </ModelStructure>
</fmiModelDescription>
