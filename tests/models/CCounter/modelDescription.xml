<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="CCounter"
  guid="{8c4e0f6e-6f1d-4a8e-9d2a-ccc0a1e2b3f4}"
  description="Test FMU of tests/fmi_host.py: integrates k u into x (a few lines of C, no Python)"
  generationTool="railcart tests (hand-written)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="CCounter"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>

  <LogCategories>
    <Category name="logStatusError" description="errors"/>
    <Category name="logAll" description="every message"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"
      description="the rate integrated (held over a step)"><Real start="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="x" valueReference="1" causality="output" variability="continuous"
      initial="exact" description="the state: x(t0) = start, x += k u h each step unless hold"><Real start="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"
      initial="exact" description="gain (finite)"><Real start="1"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="n" valueReference="3" causality="output" variability="discrete"
      initial="exact" description="steps taken"><Integer start="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="hold" valueReference="4" causality="input" variability="discrete"
      description="true: x keeps its value over the step"><Boolean start="false"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="label" valueReference="5" causality="parameter" variability="fixed"
      initial="exact" description="a name, logged at exitInitializationMode"><String start="counter"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="fault" valueReference="6" causality="parameter" variability="fixed"
      initial="exact" description="0 none; 1 doStep writes through a NULL pointer (crashes); 2 doStep returns fmi2Discard"><Integer start="0"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
      <Unknown index="4"/>
    </Outputs>
  </ModelStructure>

</fmiModelDescription>
