"""The rotor's equations of motion: parameters, motor torque, the stators and contact forces, right-hand side."""
