"""The rotor's equations of motion: parameters, motor torque, contact forces, right-hand side."""
