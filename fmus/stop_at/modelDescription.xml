<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="stop_at" guid="{b2db0008-a281-46e7-8b4c-64ee753e95b0}"
  description="y = t + u; requests termination at stop_time (bench test FMU)"
  generationTool="bench fmus/common" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="stop_at" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 --><ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real unit="s" start="0"/></ScalarVariable>
    <!-- index 2 --><ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real unit="s"/></ScalarVariable>
    <!-- index 3 --><ScalarVariable name="stop_time" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.5"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1"/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
