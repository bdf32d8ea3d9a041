<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="feedthrough"
  guid="{307dbb8a-f30d-40eb-b07c-fec0c3caa8ea}"
  description="y = gain*u + offset (direct feedthrough) and the integral of u (bench test FMU)"
  generationTool="bench fmus/common"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="feedthrough"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad.s"><BaseUnit rad="1" s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <!-- index 1 --><ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real unit="rad" start="0"/></ScalarVariable>
    <!-- index 2 --><ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated" description="gain*u + offset"><Real unit="rad"/></ScalarVariable>
    <!-- index 3 --><ScalarVariable name="integral" valueReference="3" causality="output" variability="continuous" initial="calculated" description="integral of u"><Real unit="rad.s"/></ScalarVariable>
    <!-- index 4 --><ScalarVariable name="gain" valueReference="4" causality="parameter" variability="tunable" initial="exact"><Real start="2"/></ScalarVariable>
    <!-- index 5 --><ScalarVariable name="offset" valueReference="5" causality="parameter" variability="tunable" initial="exact"><Real unit="rad" start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="3" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1 4 5"/>
      <Unknown index="3" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
