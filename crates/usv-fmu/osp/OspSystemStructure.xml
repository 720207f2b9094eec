<?xml version="1.0" encoding="UTF-8"?>
<!-- The vessel FMU alone under a constant command: 100 N surge, 5 N m yaw (a steady turn).
     Export the FMU beside this file first: usvdyn export-fmu vessel.fmu (docs/guide/fmu.md).
     Run: cosim run OspSystemStructure.xml -d 40   (or libcosimpy's from_osp_config_file). -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>0.01</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="vessel" source="vessel.fmu" stepSize="0.01">
      <InitialValues>
        <InitialValue variable="tau[0]"><Real value="100.0"/></InitialValue>
        <InitialValue variable="tau[2]"><Real value="5.0"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections/>
</OspSystemStructure>
