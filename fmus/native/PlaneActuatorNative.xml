<?xml version="1.0" encoding="UTF-8"?>
<!-- modelDescription.xml of PlaneActuatorNative (fmus/native/plane_actuator_native.c).
     Same variables (names, causality, units, value references) as the pythonfmu FMU
     PlaneActuator, so either can stand in a scenario; the guid must equal MODEL_GUID
     of the C source (fmus/native/build_native.py checks). -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="PlaneActuatorNative"
  guid="{3c5e8a1e-1976-4b2d-9c11-a0c7e5a7b001}"
  description="Plane/rudder actuator, native C: first-order lag (time constant 0.667 s) followed by a position limit (35 deg, optionally the speed schedule 0.015 rad/ft * LIM(U)), optionally the same limit on the command before the lag, and an optional rate limit, without wind-up; a port of subpilot.actuator.PlaneActuator"
  author="subpilot developers"
  license="MIT"
  version="0.1.0"
  generationTool="subpilot fmus/native/build_native.py (hand-written C)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
	<CoSimulation
	  modelIdentifier="PlaneActuatorNative"
	  needsExecutionTool="false"
	  canHandleVariableCommunicationStepSize="true"
	  canInterpolateInputs="false"
	  maxOutputDerivativeOrder="0"
	  canRunAsynchronuously="false"
	  canBeInstantiatedOnlyOncePerProcess="false"
	  canNotUseMemoryManagementFunctions="true"
	  canGetAndSetFMUstate="true"
	  canSerializeFMUstate="true"
	  providesDirectionalDerivative="false">
		<SourceFiles>
			<File name="plane_actuator_native.c"/>
		</SourceFiles>
	</CoSimulation>
	<UnitDefinitions>
		<Unit name="deg">
			<BaseUnit rad="1" factor="0.017453292519943295"/>
		</Unit>
		<Unit name="deg/s">
			<BaseUnit rad="1" s="-1" factor="0.017453292519943295"/>
		</Unit>
		<Unit name="ft/s">
			<BaseUnit m="1" s="-1" factor="0.3048"/>
		</Unit>
		<Unit name="rad/ft">
			<BaseUnit rad="1" m="-1" factor="3.280839895013123"/>
		</Unit>
		<Unit name="s">
			<BaseUnit s="1"/>
		</Unit>
	</UnitDefinitions>
	<TypeDefinitions>
		<SimpleType name="Angle_deg">
			<Real quantity="Angle" unit="deg"/>
		</SimpleType>
		<SimpleType name="AngularVelocity_deg_per_s">
			<Real quantity="AngularVelocity" unit="deg/s"/>
		</SimpleType>
		<SimpleType name="Velocity_ft_per_s">
			<Real quantity="Velocity" unit="ft/s"/>
		</SimpleType>
		<SimpleType name="AngleGradient_rad_per_ft">
			<Real quantity="AngleGradient" unit="rad/ft"/>
		</SimpleType>
		<SimpleType name="Time_s">
			<Real quantity="Time" unit="s"/>
		</SimpleType>
	</TypeDefinitions>
	<LogCategories>
		<Category name="logStatusWarning" description="Log messages with fmi2Warning status."/>
		<Category name="logStatusDiscard" description="Log messages with fmi2Discard status."/>
		<Category name="logStatusError" description="Log messages with fmi2Error status."/>
		<Category name="logStatusFatal" description="Log messages with fmi2Fatal status."/>
		<Category name="logAll" description="Log all messages (debug: one line per step)."/>
	</LogCategories>
	<DefaultExperiment startTime="0.0" stopTime="400.0" stepSize="0.01"/>
	<ModelVariables>
		<!-- index 1 -->
		<ScalarVariable name="command_deg" valueReference="0" description="Commanded plane or rudder angle, deg" causality="input" variability="continuous">
			<Real start="0" declaredType="Angle_deg" unit="deg"/>
		</ScalarVariable>
		<!-- index 2 -->
		<ScalarVariable name="speed_fps" valueReference="1" description="Measured forward speed, ft/s, for the speed-dependent limit schedule" causality="input" variability="continuous">
			<Real start="0" declaredType="Velocity_ft_per_s" unit="ft/s"/>
		</ScalarVariable>
		<!-- index 3 -->
		<ScalarVariable name="angle_deg" valueReference="2" description="Actual plane or rudder angle, deg (lagged, limited)" causality="output" variability="continuous" initial="calculated">
			<Real declaredType="Angle_deg" unit="deg"/>
		</ScalarVariable>
		<!-- index 4 -->
		<ScalarVariable name="time_constant_s" valueReference="3" description="Time constant of the first-order actuator lag, s (DSL REALPL(0.667))" causality="parameter" variability="fixed" initial="exact">
			<Real start="0.667" declaredType="Time_s" unit="s"/>
		</ScalarVariable>
		<!-- index 5 -->
		<ScalarVariable name="limiter_on" valueReference="4" description="Apply the position limit (max_angle_deg, or the speed schedule) to the angle; off reproduces the thesis's unclamped runs" causality="parameter" variability="fixed" initial="exact">
			<Boolean start="true"/>
		</ScalarVariable>
		<!-- index 6 -->
		<ScalarVariable name="max_angle_deg" valueReference="5" description="Mechanical position limit, deg" causality="parameter" variability="fixed" initial="exact">
			<Real start="35" declaredType="Angle_deg" unit="deg"/>
		</ScalarVariable>
		<!-- index 7 -->
		<ScalarVariable name="speed_schedule_on" valueReference="6" description="Use the speed-dependent limit min(max_angle, gain * LIM(U)) on the measured speed" causality="parameter" variability="fixed" initial="exact">
			<Boolean start="false"/>
		</ScalarVariable>
		<!-- index 8 -->
		<ScalarVariable name="schedule_gain_rad_per_ft" valueReference="7" description="Design gain of the speed-dependent plane limit, rad/ft (0.015)" causality="parameter" variability="fixed" initial="exact">
			<Real start="0.015" declaredType="AngleGradient_rad_per_ft" unit="rad/ft"/>
		</ScalarVariable>
		<!-- index 9 -->
		<ScalarVariable name="rate_limit_deg_s" valueReference="8" description="Slew-rate limit, deg/s (0: none; the physical actuator's 52.5, 35 deg per time constant)" causality="parameter" variability="fixed" initial="exact">
			<Real start="0" declaredType="AngularVelocity_deg_per_s" unit="deg/s"/>
		</ScalarVariable>
		<!-- index 10 -->
		<ScalarVariable name="initial_angle_deg" valueReference="9" description="Initial angle, deg" causality="parameter" variability="fixed" initial="exact">
			<Real start="0" declaredType="Angle_deg" unit="deg"/>
		</ScalarVariable>
		<!-- index 11 -->
		<ScalarVariable name="command_limit_on" valueReference="10" description="With the limiter on: limit the command to the position limit before the lag too (the physical actuator; off: only the angle is clamped)" causality="parameter" variability="fixed" initial="exact">
			<Boolean start="false"/>
		</ScalarVariable>
	</ModelVariables>
	<ModelStructure>
		<Outputs>
			<Unknown index="3" dependencies=""/>
		</Outputs>
		<InitialUnknowns>
			<Unknown index="3"/>
		</InitialUnknowns>
	</ModelStructure>
</fmiModelDescription>
