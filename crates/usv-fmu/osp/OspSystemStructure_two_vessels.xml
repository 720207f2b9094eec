<?xml version="1.0" encoding="UTF-8"?>
<!-- Two instances of the vessel FMU coupled through OSP-IS variable groups: the thrust that
     "pusher" applies (tau_sat, groups applied_thrust_force/torque) acts on "pushed" as its
     external force (groups external_force/torque). A toy coupling that exercises libcosim's
     group connections and usv_dyn_vessel_OspModelDescription.xml; the coupling lags one communication
     step, as every fixed-step co-simulation does.
     Needs vessel.fmu and usv_dyn_vessel_OspModelDescription.xml beside this file (usvdyn export-fmu vessel.fmu). -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>0.01</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="pusher" source="vessel.fmu" stepSize="0.01">
      <InitialValues>
        <InitialValue variable="tau[0]"><Real value="100.0"/></InitialValue>
        <InitialValue variable="tau[2]"><Real value="5.0"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="pushed" source="vessel.fmu" stepSize="0.01"/>
  </Simulators>
  <Connections>
    <VariableGroupConnection>
      <VariableGroup simulator="pusher" name="applied_thrust_force"/>
      <VariableGroup simulator="pushed" name="external_force"/>
    </VariableGroupConnection>
    <VariableGroupConnection>
      <VariableGroup simulator="pusher" name="applied_thrust_torque"/>
      <VariableGroup simulator="pushed" name="external_torque"/>
    </VariableGroupConnection>
  </Connections>
</OspSystemStructure>
