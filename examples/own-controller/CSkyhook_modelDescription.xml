<?xml version="1.0" encoding="UTF-8"?>
<!-- A skyhook controller written in C (skyhook.c): F_cmd = sat(-d_sky * xd_c, F_max).
     The guid must equal SKYHOOK_GUID in skyhook.c; build.py checks it. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="CSkyhook"
  guid="{8d1c5f2a-4b7e-4c39-9e61-2f0a7b3c5d94}"
  description="Skyhook damping of the chassis velocity as a force demand, written in C"
  generationTool="hand-written (examples/own-controller)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="CSkyhook"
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

  <UnitDefinitions>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="errors (always logged)"/>
  </LogCategories>

  <DefaultExperiment startTime="0.0" stopTime="3.0" stepSize="0.001"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="d_sky" valueReference="0" causality="parameter" variability="fixed" initial="exact"
                    description="skyhook damping">
      <Real unit="N.s/m" start="2000.0" min="0.0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="F_max" valueReference="1" causality="parameter" variability="fixed" initial="exact"
                    description="force limit">
      <Real unit="N" start="4000.0" min="0.0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="xd_c" valueReference="2" causality="input" variability="continuous"
                    description="chassis velocity">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="F_cmd" valueReference="3" causality="output" variability="continuous" initial="exact"
                    description="actuator force demand, held over the step">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
    </Outputs>
  </ModelStructure>

</fmiModelDescription>
