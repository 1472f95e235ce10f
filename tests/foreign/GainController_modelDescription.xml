<?xml version="1.0" encoding="UTF-8"?>
<!-- A hand-written FMI 2.0 CS FMU (tests/foreign/gain_controller.c): u_v = k * x_cw + offset.
     The guid must equal GAIN_GUID in gain_controller.c; build.py checks it. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="GainController"
  guid="{3f6d2b8e-9c41-4e7a-b5d2-0a8c6e1f4b27}"
  description="Static gain u_v = k * x_cw + offset, written in C (not pythonfmu)"
  generationTool="hand-written (tests/foreign)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="GainController"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false"/>

  <LogCategories>
    <Category name="logStatusError" description="errors (always logged)"/>
    <Category name="logCalls" description="life-cycle calls, while debug logging is on"/>
  </LogCategories>

  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.001"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed" initial="exact"
                    description="gain, V per m">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="offset" valueReference="1" causality="parameter" variability="fixed" initial="exact"
                    description="output offset">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="x_cw" valueReference="2" causality="input" variability="continuous"
                    description="suspension deflection">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="spare" valueReference="3" causality="input" variability="continuous"
                    description="an input meant to be left unconnected; not used">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="u_v" valueReference="4" causality="output" variability="continuous" initial="calculated"
                    description="k * x_cw + offset">
      <Real/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="3"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5" dependencies="1 2 3"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
