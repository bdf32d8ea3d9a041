<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="lag"
  guid="{7e39dc9d-7026-458a-9247-68271f0762bf}"
  description="First-order lag K/(T s + 1) (bench test FMU)"
  generationTool="bench fmus/common"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="lag"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <!-- index 1 --><ScalarVariable name="u" valueReference="1" causality="input" variability="continuous" description="input"><Real start="0"/></ScalarVariable>
    <!-- index 2 --><ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated" description="lag output"><Real/></ScalarVariable>
    <!-- index 3 --><ScalarVariable name="K" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="static gain"><Real start="1"/></ScalarVariable>
    <!-- index 4 --><ScalarVariable name="T" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="time constant"><Real unit="s" start="0.1"/></ScalarVariable>
    <!-- index 5 --><ScalarVariable name="y0" valueReference="5" causality="parameter" variability="fixed" initial="exact" description="initial output"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
