<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="nan_after" guid="{648739b3-1626-46e3-b487-cd8b5d9cbc6d}"
  description="y = sqrt(t_nan - t), NaN after t_nan (bench test FMU)"
  generationTool="bench fmus/common" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="nan_after" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 --><ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <!-- index 2 --><ScalarVariable name="t_nan" valueReference="2" causality="parameter" variability="fixed" initial="exact"><Real unit="s" start="0.25"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="1" dependencies="2"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
