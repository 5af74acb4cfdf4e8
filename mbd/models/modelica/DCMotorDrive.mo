within ;
package DCMotorDrive "mbd's dc_motor (mbd/models/dc_motor.py) built from MSL 4.1.0 components"
  import SI = Modelica.Units.SI;

  model StribeckFriction
    "mbd's RotationalStribeckFriction: tanh(w/v_reg) (F_C + (F_S - F_C) exp(-|w/v_S|^delta)) + F_v w"
    extends Modelica.Mechanics.Rotational.Interfaces.PartialCompliant;
    parameter SI.Torque F_C = 5e-3 "Coulomb friction";
    parameter SI.Torque F_S = 8e-3 "static friction";
    parameter SI.AngularVelocity v_S = 0.5 "Stribeck velocity";
    parameter Real delta = 2.0 "Stribeck exponent";
    parameter Real F_v(unit="N.m.s/rad") = 2e-4 "viscous";
    parameter SI.AngularVelocity v_reg = 1e-3 "regularisation velocity";
    SI.AngularVelocity v "relative velocity b - a";
  equation
    v = der(phi_rel);
    tau = tanh(v/v_reg)*(F_C + (F_S - F_C)*exp(-abs(v/v_S)^delta)) + F_v*v;
  end StribeckFriction;

  model DCMotor "armature R, L, EMF k, rotor J, bearing b (mbd's library DCMotor)"
    parameter SI.Resistance R = 1.0 "armature resistance";
    parameter SI.Inductance L = 2e-3 "armature inductance";
    parameter SI.ElectricalTorqueConstant k = 0.05 "torque constant";
    parameter SI.Inertia J = 2e-5 "rotor inertia";
    parameter SI.RotationalDampingConstant b = 1e-6 "viscous bearing friction";
    Modelica.Electrical.Analog.Interfaces.PositivePin p;
    Modelica.Electrical.Analog.Interfaces.NegativePin n;
    Modelica.Mechanics.Rotational.Interfaces.Flange_b flange;
    Modelica.Electrical.Analog.Basic.Resistor resistor(R = R);
    Modelica.Electrical.Analog.Basic.Inductor inductor(L = L);
    Modelica.Electrical.Analog.Basic.RotationalEMF emf(k = k);
    Modelica.Mechanics.Rotational.Components.Inertia rotor(J = J);
    Modelica.Mechanics.Rotational.Components.Damper bearing(d = b);
    Modelica.Mechanics.Rotational.Components.Fixed housing;
  equation
    connect(p, resistor.p);
    connect(resistor.n, inductor.p);
    connect(inductor.n, emf.p);
    connect(emf.n, n);
    connect(emf.flange, rotor.flange_a);
    connect(housing.flange, bearing.flange_a);
    connect(bearing.flange_b, rotor.flange_a);
    connect(rotor.flange_b, flange);
  end DCMotor;

  model Drive "voltage-driven DC motor, gear, load inertia and load friction"
    Modelica.Blocks.Interfaces.RealInput u(unit = "V") "armature voltage";
    Modelica.Blocks.Interfaces.RealOutput phi(unit = "rad") "load angle";
    Modelica.Blocks.Interfaces.RealOutput w(unit = "rad/s") "load speed";
    Modelica.Blocks.Interfaces.RealOutput i(unit = "A") "armature current";
    Modelica.Electrical.Analog.Sources.SignalVoltage source;
    Modelica.Electrical.Analog.Basic.Ground ground;
    Modelica.Electrical.Analog.Sensors.CurrentSensor ammeter;
    DCMotor motor;
    Modelica.Mechanics.Rotational.Components.IdealGear gear(ratio = 10.0);
    Modelica.Mechanics.Rotational.Components.Inertia load(
      J = 5e-3, phi(start = 0, fixed = true), w(start = 0, fixed = true));
    StribeckFriction friction;
    Modelica.Mechanics.Rotational.Components.Fixed housing;
    Modelica.Mechanics.Rotational.Sensors.AngleSensor angle;
    Modelica.Mechanics.Rotational.Sensors.SpeedSensor speed;
  equation
    connect(u, source.v);
    connect(source.p, ammeter.p);
    connect(ammeter.n, motor.p);
    connect(motor.n, source.n);
    connect(source.n, ground.p);
    connect(motor.flange, gear.flange_a);
    connect(gear.flange_b, load.flange_a);
    connect(load.flange_b, friction.flange_b);
    connect(housing.flange, friction.flange_a);
    connect(load.flange_b, angle.flange);
    connect(load.flange_b, speed.flange);
    connect(angle.phi, phi);
    connect(speed.w, w);
    connect(ammeter.i, i);
    annotation(experiment(StopTime = 0.5, Interval = 1e-3));
  end Drive;
  model SpeedPI
    "Drive under a discrete speed PI written in Modelica: mbd's DiscretePI (1 ms, anti-windup, +-24 V)"
    parameter SI.Time Ts = 1e-3 "sample period";
    parameter Real k = 0.8 "proportional gain";
    parameter SI.Time Ti = 0.05 "integral time";
    parameter SI.Time Tt = 0.02 "anti-windup tracking time";
    parameter SI.Voltage u_min = -24 "lower output limit";
    parameter SI.Voltage u_max = 24 "upper output limit";
    Modelica.Blocks.Interfaces.RealInput w_ref(unit = "rad/s", start = 20) "load speed reference";
    Modelica.Blocks.Interfaces.RealOutput w(unit = "rad/s") "load speed";
    Modelica.Blocks.Interfaces.RealOutput i(unit = "A") "armature current";
    Drive drive;
    discrete Real x_i(start = 0, fixed = true, unit = "V") "integral part";
    discrete Real e(start = 0, fixed = true, unit = "rad/s") "control error";
    discrete Real v(start = 0, fixed = true, unit = "V") "unlimited command";
    discrete Real u(start = 0, fixed = true, unit = "V") "armature voltage command";
  equation
    drive.u = u;
    w = drive.w;
    i = drive.i;
    when sample(0, Ts) then
      e = w_ref - drive.w;
      v = k*e + pre(x_i);
      u = min(max(v, u_min), u_max);
      x_i = pre(x_i) + k*Ts/Ti*e + Ts/Tt*(u - v);
    end when;
    annotation(experiment(StopTime = 0.5, Interval = 1e-3));
  end SpeedPI;
end DCMotorDrive;
